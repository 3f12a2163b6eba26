"""The answers of a study, in SQLite: one row per answer, nothing acknowledged is ever lost.

- WAL journal, ``synchronous=FULL``: an answer is on disk before the server acknowledges it, so a
  server killed with SIGKILL (or a power cut) and restarted has every acknowledged answer;
- ``UNIQUE(participant, item)``: a replayed or doubled submission cannot add a second row;
- the Likert ranges are ``CHECK`` constraints as well as checks in the app.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any, Iterator

from ..errors import DatasetError

DB_NAME = "answers.sqlite"
_SCHEMA = """
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY,
    created REAL NOT NULL,
    plan TEXT NOT NULL,                -- JSON: the pages (songs) and item order of this participant
    attention_page INTEGER NOT NULL,
    attention_answer INTEGER NOT NULL, -- the known answer of the attention item
    attention_given INTEGER,
    gender TEXT,
    age TEXT,
    finished REAL
);
CREATE TABLE IF NOT EXISTS answers (
    participant TEXT NOT NULL REFERENCES participants(id),
    item TEXT NOT NULL,
    quality INTEGER NOT NULL CHECK (quality BETWEEN 1 AND 5),
    sync INTEGER NOT NULL CHECK (sync BETWEEN 1 AND 5),
    watched REAL NOT NULL CHECK (watched >= 0),
    created REAL NOT NULL,
    UNIQUE (participant, item)
);
"""


class Duplicate(Exception):
    """The participant already answered this (a replay, or a second server's copy)."""


class Finished(Exception):
    """The participant has finished the study: nothing more is stored for them."""


class Store:
    """One study's answers; safe to share between the server's threads."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        try:
            with self._connect() as con:
                con.execute("PRAGMA journal_mode=WAL")
                con.executescript(_SCHEMA)
        except sqlite3.OperationalError as exc:  # a read-only folder or file, a full disk
            raise DatasetError(f"{self.path}: cannot open the study's answers database ({exc}); the study "
                               f"folder must be writable") from None

    def _connect(self) -> sqlite3.Connection:
        con = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        con.execute("PRAGMA synchronous=FULL")
        con.execute("PRAGMA foreign_keys=ON")
        return con

    def _run(self, sql: str, args: tuple = ()) -> list[tuple]:
        """One statement in its own transaction; its rows."""
        return self._transaction(sql, args, lambda cursor: cursor.fetchall())

    def _changed(self, sql: str, args: tuple = ()) -> int:
        """One write in its own transaction; the number of rows it changed. A condition in
        the statement is then checked and written in one step, even with two servers on the
        folder."""
        return self._transaction(sql, args, lambda cursor: cursor.rowcount)

    def _transaction(self, sql: str, args: tuple, result: Any) -> Any:
        with self._lock:
            con = self._connect()
            try:
                con.execute("BEGIN IMMEDIATE")
                out = result(con.execute(sql, args))
                con.execute("COMMIT")
                return out
            except BaseException:
                con.execute("ROLLBACK")
                raise
            finally:
                con.close()

    def add_participant(self, pid: str, *, plan: list, attention_page: int, attention_answer: int) -> None:
        self._run("INSERT INTO participants (id, created, plan, attention_page, attention_answer) "
                  "VALUES (?, ?, ?, ?, ?)", (pid, time.time(), json.dumps(plan), attention_page, attention_answer))

    def participant(self, pid: str) -> dict[str, Any] | None:
        rows = self._run("SELECT id, plan, attention_page, attention_answer, attention_given, gender, age, finished "
                         "FROM participants WHERE id = ?", (pid,))
        if not rows:
            return None
        keys = ("id", "plan", "attention_page", "attention_answer", "attention_given", "gender", "age", "finished")
        record = dict(zip(keys, rows[0]))
        record["plan"] = json.loads(record["plan"])
        record["answered"] = [r[0] for r in self._run("SELECT item FROM answers WHERE participant = ?", (pid,))]
        return record

    def set_demographics(self, pid: str, *, gender: str | None, age: str | None) -> None:
        """Store them once; :class:`Duplicate` if they were given before."""
        if not self._changed("UPDATE participants SET gender = ?, age = ? WHERE id = ? AND gender IS NULL "
                             "AND age IS NULL", (gender, age, pid)):
            raise Duplicate("demographics")

    def set_attention(self, pid: str, value: int) -> None:
        """Store the attention answer once; :class:`Duplicate` if it was given before."""
        if not self._changed("UPDATE participants SET attention_given = ? WHERE id = ? AND attention_given IS NULL",
                             (value, pid)):
            raise Duplicate("attention")

    def finish(self, pid: str) -> None:
        self._run("UPDATE participants SET finished = COALESCE(finished, ?) WHERE id = ?", (time.time(), pid))

    def add_answer(self, pid: str, item: str, *, quality: int, sync: int, watched: float) -> None:
        """Store one answer; :class:`Duplicate` if the participant answered the item before,
        :class:`Finished` if they have finished (checked in the same step as the write)."""
        try:
            stored = self._changed("INSERT INTO answers (participant, item, quality, sync, watched, created) "
                                   "SELECT ?, ?, ?, ?, ?, ? WHERE EXISTS (SELECT 1 FROM participants "
                                   "WHERE id = ? AND finished IS NULL)",
                                   (pid, item, quality, sync, watched, time.time(), pid))
        except sqlite3.IntegrityError as exc:
            if "UNIQUE" in str(exc):
                raise Duplicate(item) from None
            raise
        if not stored:
            raise Finished(pid)

    def participants(self) -> Iterator[dict[str, Any]]:
        keys = ("id", "attention_answer", "attention_given", "gender", "age", "finished")
        for row in self._run(f"SELECT {', '.join(keys)} FROM participants ORDER BY created"):
            yield dict(zip(keys, row))

    def answers(self) -> list[tuple[str, str, int, int, float]]:
        """Every answer: (participant, item, quality, sync, watched), in the order given."""
        return self._run("SELECT participant, item, quality, sync, watched FROM answers ORDER BY rowid")
