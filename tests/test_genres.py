"""Genre control: the names, the networks' genre input, generate --genre, training with genres,
and genre accuracy in metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from danceanyway.cli import main
from danceanyway.config import ModelConfig
from danceanyway.errors import ConfigError
from danceanyway.genres import AUTO, CODES, GENRES, genre_index, parse_genre
from danceanyway.models import DanceAnyWayModel
from danceanyway.models.model import example_inputs
from fixtures.audio import click_track
from fixtures.models import make_model_file


@pytest.fixture(scope="module")
def genre_model(tmp_path_factory):
    return make_model_file(tmp_path_factory.mktemp("genre-model") / "genres.pt", seed_bank_size=4, genres=True)


@pytest.fixture(scope="module")
def songs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("songs")
    return [click_track(folder / f"song{i}.wav", seconds=6.0, bpm=100 + 20 * i) for i in range(2)]


def test_names_and_codes_any_case():
    assert len(GENRES) == 14 and len(set(GENRES)) == 14
    assert parse_genre("Krump") == parse_genre("KR") == parse_genre("gKR") == parse_genre(" kr ") == "krump"
    assert parse_genre("W") == "waltz" and parse_genre("la-hiphop") == "la-hiphop"
    assert {parse_genre(code) for code in CODES} == set(GENRES)
    assert genre_index("waltz") == 13 and genre_index(None) == AUTO == 14
    for bad in ("disco", "", None, 3, "cha cha"):
        with pytest.raises(ConfigError) as info:
            parse_genre(bad)
        message = str(info.value)
        assert "\n" not in message and all(name in message for name in GENRES)


@pytest.mark.parametrize("film", [False, True], ids=["inputs", "film"])
def test_the_genre_input_starts_at_zero_and_then_sets_the_dance(film):
    """A fresh genre input changes nothing (fine-tuning starts from the model without it);
    trained genre vectors give each genre its own dance from the same music and seed. With
    ``genre_film`` the per-block FiLM alone already does."""
    torch.manual_seed(0)
    plain = DanceAnyWayModel(ModelConfig.preset("tiny")).eval()
    cfg = ModelConfig.preset("tiny").replace(genres=len(GENRES), genre_film=film)
    with_genres = DanceAnyWayModel(cfg).eval()
    missing = with_genres.load_state_dict(plain.state_dict(), strict=False).missing_keys
    films = [f"rps.genre_film_{stack}.{i}.embedding.table.weight"
             for stack, blocks in (("enc", cfg.rps_blocks), ("z", cfg.z_blocks), ("u", cfg.u_blocks))
             for i in range(blocks)] if film else []
    assert sorted(missing) == sorted(["bps.genre.table.weight", "disc.genre.table.weight",
                                      "rps.genre_enc.table.weight", "rps.genre_z.table.weight", *films])
    x = example_inputs(with_genres.cfg, generator=torch.Generator().manual_seed(1))
    step = dict(mfcc=x["mfcc"], chroma=x["chroma"], beat_frames=x["beat_frames"], beat_mask=x["beat_mask"],
                seed_beat_mask=x["seed_beat_mask"], seed_bones=x["bones"][:, :with_genres.cfg.seed_frames],
                seed_beat_bones=x["beat_bones"], noise=torch.zeros(1, x["mfcc"].shape[1], with_genres.cfg.rps_noise_dim))
    krump, waltz = (torch.tensor([genre_index(name)]) for name in ("krump", "waltz"))

    def randomise(part: str) -> None:
        for name, param in with_genres.named_parameters():
            if part in name:
                param.normal_()

    with torch.no_grad():
        reference, _ = plain.window_step(**step)
        same, _ = with_genres.window_step(**step, genre=krump)
        assert torch.equal(reference, same)
        if film:
            randomise(".genre_film")
            apart = with_genres.window_step(**step, genre=krump)[0] - with_genres.window_step(**step, genre=waltz)[0]
            assert apart.norm(dim=-1).mean() > 0.05
        randomise(".genre")
        apart = with_genres.window_step(**step, genre=krump)[0] - with_genres.window_step(**step, genre=waltz)[0]
        logits = with_genres.disc(x["bones"].expand(2, -1, -1, -1), genre=torch.tensor([0, 13]))
    assert apart.norm(dim=-1).mean() > 0.05
    assert logits[0] != logits[1]
    with pytest.raises(ValueError, match="genre"):
        with_genres.window_step(**step, genre=torch.tensor([15]))


def test_generate_dances_the_genre_asked_for_into_every_output(genre_model, songs, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["generate", *map(str, songs), "--checkpoint", str(genre_model), "--genre", "KR",
                 "--format", "npz,html,glb", "-o", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    for song in songs:
        with np.load(out / f"{song.stem}.npz") as npz:
            assert json.loads(str(npz["metadata"]))["genre"] == "krump"
        assert "<title>song" in (out / f"{song.stem}.html").read_text() and \
            "· krump</title>" in (out / f"{song.stem}.html").read_text()
    from danceanyway import generate

    krump = generate(songs[0], checkpoint=genre_model, genre="krump", end=5.0)
    waltz = generate(songs[0], checkpoint=genre_model, genre="Waltz", end=5.0)
    auto = generate(songs[0], checkpoint=genre_model, end=5.0)
    assert waltz.metadata["genre"] == "waltz" and auto.metadata["genre"] == "auto"
    assert np.abs(krump.joints - waltz.joints).mean() > 1e-3
    # the first 2 s come from the seed bank's windows of the genre (entries 0-3: break, house, ...)
    house = generate(songs[0], checkpoint=genre_model, genre="house", end=5.0)
    assert house.metadata["seed_motion"] == "seed_bank[0]"


def test_a_bad_genre_is_one_line_and_writes_nothing(genre_model, tiny_model, songs, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["generate", str(songs[0]), "--checkpoint", str(genre_model), "--genre", "disco", "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code != 0 and len(err.splitlines()) == 1 and "disco" in err and "waack" in err
    code = main(["generate", str(songs[0]), "--checkpoint", str(tiny_model), "--genre", "pop", "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code != 0 and len(err.splitlines()) == 1 and "no genre input" in err
    assert not out.exists() or not any(out.iterdir())


def test_the_cache_knows_genres_and_training_balances_them(tmp_path):
    from danceanyway.data import ClipDataset, prepare_cache
    from fixtures.dwm import write_dataset
    from fixtures.motionmind import write_clip

    dwm = tmp_path / "dwm"
    write_dataset(dwm)
    street = tmp_path / "street"
    street.mkdir()
    for i in range(6):
        write_clip(street, f"gKR_sBM_cAll_d0{i % 3 + 1}_mKR{i % 6}_ch0{i + 1}", frames=600)
    cache = tmp_path / "cache"
    prepare_cache(cache, {"dwm": dwm, "motionmind": street}, progress=False)
    index = json.loads((cache / "index.json").read_text())
    genres = {seq: entry["genre"] for seq, entry in index["sequences"].items()}
    assert genres["DANCE_C_1"] == "cha-cha" and genres["DANCE_W_1"] == "waltz"
    assert {g for s, g in genres.items() if s.startswith("gKR")} == {"krump"}
    # the street clips dance to the ballroom songs, stretched: their genre is never hidden
    own = {seq: entry["own_music"] for seq, entry in index["sequences"].items()}
    assert all(own[s] for s in own if s.startswith("DANCE")) and not any(own[s] for s in own if s.startswith("gKR"))
    plain = ClipDataset(cache, "train")
    balanced = ClipDataset(cache, "train", balance_genres=True)
    count = lambda d: {g: sum(d.genre_of(i) == g for i in range(len(d))) for g in set(map(d.genre_of, range(len(d))))}
    before, after = count(plain), count(balanced)
    largest = max(before.values())
    for g, n in before.items():
        assert after[g] == n * min(8, max(1, round(0.15 * largest / n)))
    item = plain[0]
    assert item["genre"].dtype == torch.int64 and int(item["genre"]) == genre_index(genres[item["seq"]])


def test_a_dance_without_genre_starts_from_the_no_genre_slots_own_clips():
    from danceanyway.seeds import genre_bank

    bank = {"bones": torch.arange(4.0), "genre": torch.tensor([0, 1, 11, 13]),
            "own_music": torch.tensor([False, False, True, True])}
    assert genre_bank(bank, None)["genre"].tolist() == [11, 13]  # rumba, waltz: danced to their songs
    assert genre_bank(bank, "house")["bones"].tolist() == [1.0]
    assert genre_bank(bank, "tango") is bank  # a genre the bank has no window of: all of it
    older = {k: v for k, v in bank.items() if k != "own_music"}  # a model file from before
    assert genre_bank(older, None) is older


def test_a_file_with_no_genre_networks_dances_them_without_a_genre(genre_model, songs, tmp_path):
    from danceanyway.errors import CheckpointError
    from danceanyway.model_file import attach_no_genre_networks, load_model
    from danceanyway.dancer import generate

    plain = make_model_file(tmp_path / "plain.pt", seed_bank_size=4)  # no genre input at all
    joined = attach_no_genre_networks(genre_model, plain, tmp_path / "joined.pt")

    def dance(path, genre=None):
        return generate(songs[0], checkpoint=path, end=4.0, fps=30, seed=0, seed_motion="idle", genre=genre)

    # without --genre the attached networks dance; with one, the file's own (genre) networks
    assert np.array_equal(dance(joined).joints, dance(plain).joints)
    assert np.array_equal(dance(joined, "krump").joints, dance(genre_model, "krump").joints)
    assert not np.allclose(dance(joined).joints, dance(genre_model).joints)
    no_genre = dance(joined)
    assert no_genre.metadata["genre"] == "auto" and no_genre.metadata["checkpoint"] == str(joined)
    # weights equal in both files are stored once: a file joined with itself barely grows
    itself = attach_no_genre_networks(genre_model, genre_model, tmp_path / "itself.pt")
    assert itself.stat().st_size < 1.1 * genre_model.stat().st_size
    assert load_model(itself, device="cpu").no_genre_model is not None
    with pytest.raises(CheckpointError, match="missing.pt"):
        attach_no_genre_networks(genre_model, tmp_path / "missing.pt", tmp_path / "never.pt")
    assert not (tmp_path / "never.pt").exists()


def test_the_attached_networks_no_genre_slot_is_the_mean_of_the_own_music_genres(genre_model, tmp_path):
    """The "no genre" vector of the networks that dance without --genre is the mean of the
    vectors of the genres that the file's seed bank records as danced to their own song."""
    from danceanyway.checkpoint import NO_GENRE_NETWORKS, load_checkpoint, save_checkpoint
    from danceanyway.model_file import attach_no_genre_networks, own_music_genres

    payload = load_checkpoint(genre_model, require=("state_dict",))
    bank = dict(payload["seed_bank"])  # windows of genres 0, 1, 2, 3; the first two their own song's
    bank["own_music"] = torch.tensor([True, True, False, False])
    payload["seed_bank"] = bank
    recorded = save_checkpoint(tmp_path / "recorded.pt", payload)
    assert own_music_genres(bank) == [GENRES[0], GENRES[1]]
    assert own_music_genres({k: v for k, v in bank.items() if k != "own_music"}) == []
    assert own_music_genres(None) == []

    other = make_model_file(tmp_path / "other.pt", seed_bank_size=4, genres=True)  # its own random vectors
    own = load_checkpoint(other, require=("state_dict",))["state_dict"]
    joined = load_checkpoint(attach_no_genre_networks(recorded, other, tmp_path / "joined.pt"),
                             require=("state_dict",))
    tables = [name for name in payload["state_dict"] if ".genre" in name and name.endswith("table.weight")]
    assert any(name.startswith("rps.") for name in tables) and any(name.startswith("bps.") for name in tables)
    for name in tables:
        attached = joined[NO_GENRE_NETWORKS]["state_dict"][name]
        assert torch.equal(joined["state_dict"][name], payload["state_dict"][name])  # the genre networks keep theirs
        assert torch.allclose(attached[AUTO], own[name][:2].mean(0))  # the attached networks' own genres
        assert not torch.allclose(attached[AUTO], own[name][AUTO])
        assert torch.equal(attached[:AUTO], own[name][:AUTO])
    # a bank that does not record its own-music windows keeps the learnt slot (older files)
    kept = load_checkpoint(attach_no_genre_networks(genre_model, genre_model, tmp_path / "kept.pt"),
                           require=("state_dict",))
    assert all(torch.equal(kept[NO_GENRE_NETWORKS]["state_dict"][n], kept["state_dict"][n]) for n in tables)


def test_the_no_genre_mean_reaches_every_genre_table_film_included():
    from danceanyway.model_file import no_genre_as_own_music_mean

    model = DanceAnyWayModel(ModelConfig.preset("tiny").replace(genres=len(GENRES), genre_film=True))
    with torch.no_grad():
        for name, param in model.named_parameters():
            if ".genre" in name:
                param.normal_(0.0, 1.0)
    payload = model.model_payload()
    state = no_genre_as_own_music_mean(payload, ["rumba", "waltz"])
    tables = [name for name in state if name.endswith("table.weight")]
    assert any("film" in name for name in tables) and len(tables) > 4
    rows = [genre_index("rumba"), genre_index("waltz")]
    for name in tables:
        assert torch.allclose(state[name][AUTO], payload["state_dict"][name][rows].mean(0)), name
    assert all(torch.equal(state[n], payload["state_dict"][n]) for n in state if n not in tables)
    assert no_genre_as_own_music_mean(payload, []) == payload["state_dict"]


def test_attaching_networks_of_another_genre_count_is_one_line(genre_model, tmp_path):
    from danceanyway.checkpoint import load_checkpoint, save_checkpoint
    from danceanyway.errors import CheckpointError
    from danceanyway.model_file import attach_no_genre_networks

    model = DanceAnyWayModel(ModelConfig.preset("tiny").replace(genres=3))
    payload = load_checkpoint(genre_model, require=("state_dict",))
    payload.update(model_config=model.cfg.to_dict(), state_dict=model.state_dict())
    fewer = save_checkpoint(tmp_path / "fewer.pt", payload)
    with pytest.raises(CheckpointError, match="know 3 genres") as info:
        attach_no_genre_networks(genre_model, fewer, tmp_path / "never.pt")
    assert "fewer.pt" in str(info.value) and "\n" not in str(info.value)
    assert not (tmp_path / "never.pt").exists()


def test_training_with_genres_from_a_model_without(tmp_path, tmp_path_factory, tiny_model, capsys):
    from fixtures.training import tiny_cache

    cache = tiny_cache(tmp_path_factory)
    common = ["--data", str(cache), "--preset", "tiny", "--max-steps", "1", "--device", "cpu", "--quiet"]
    assert main(["train", *common, "--out", str(tmp_path / "plain")]) == 0, capsys.readouterr().err
    plain = tmp_path / "plain" / "model.pt"
    run = tmp_path / "run"
    code = main(["train", *common, "--out", str(run), "--genres", "--init", str(plain)])
    assert code == 0, capsys.readouterr().err
    payload = torch.load(run / "model.pt", weights_only=True)
    assert payload["model_config"]["genres"] == len(GENRES) and "genre" in payload["seed_bank"]
    assert payload["seed_bank"]["own_music"].dtype == torch.bool
    assert payload["model_config"]["genre_film"]  # --genres gives RPS its per-block FiLM
    inputs = tmp_path / "inputs"
    code = main(["train", *common, "--out", str(inputs), "--genres", "--genres-at-inputs", "--init", str(plain)])
    assert code == 0, capsys.readouterr().err
    config = torch.load(inputs / "model.pt", weights_only=True)["model_config"]
    assert config["genres"] == len(GENRES) and not config["genre_film"]  # the genre at the inputs only
    start = torch.load(plain, weights_only=True)["state_dict"]
    bps = torch.load(run / "bps" / "last.pt", weights_only=True)["nets"]["bps"]
    assert not torch.equal(bps["head.weight"], start["bps.head.weight"])  # trained from it...
    assert (bps["head.weight"] - start["bps.head.weight"]).abs().max() < 0.05  # ...one small step
    for argv, words in ((["--genres", "--recipe", "paper"], "paper"),
                        (["--genres-at-inputs"], "needs --genres"),
                        (["--init", str(run / "bps" / "last.pt")], "model file"),
                        (["--init", str(tiny_model)], "same networks")):
        code = main(["train", *common, "--out", str(tmp_path / "other"), *argv])
        err = capsys.readouterr().err.strip()
        assert code != 0 and len(err.splitlines()) == 1 and words in err, err


def test_genre_accuracy_in_metrics(tmp_path, capsys):
    from danceanyway.metrics.evaluate import motion_genre
    from danceanyway.metrics.genre import bundled_classifier

    assert motion_genre("x", {"genre": "KR"}) == "krump" and motion_genre("x", {"genre": "auto"}) is None
    assert motion_genre("gWA_sBM_cAll_d25_mWA1_ch01") == "waack" and motion_genre("DANCE_T_3") == "tango"
    assert motion_genre("song") is None
    classifier = bundled_classifier()
    assert set(classifier.classes) == set(GENRES)
    rng = np.random.default_rng(0)
    base = np.zeros((24, 3))
    base[:, 1] = np.linspace(0.0, 1.6, 24)
    pred = tmp_path / "pred"
    pred.mkdir()
    seen = []
    from danceanyway.motion.formats.npz import write_npz
    from danceanyway.skeleton import joints_to_bones

    for i, genre in enumerate(("krump", "waltz", "pop")):
        joints = base[None] + np.cumsum(rng.normal(0, 0.01, size=(300, 24, 3)), axis=0)
        bones, root = joints_to_bones(joints[::6])
        metadata = {"fps": 60, "model_fps": 10, "duration": 5.0, "checkpoint_sha256": "x", "seed": 0,
                    "package_version": "0", "music": "song.wav", "genre": genre}
        write_npz(pred / f"d{i}.npz", joints=joints, bones=bones, root=root, beat_times=np.zeros(0),
                  metadata=metadata)
        seen.append(classifier.predict(joints) == genre)
    code = main(["metrics", "--gt", str(pred), "--pred", str(pred), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["pred"]["genre_acc"] == pytest.approx(np.mean(seen))


def test_a_carrier_song_is_stretched_onto_the_clips_beat_grid(tmp_path):
    """A real song for a street clip: at the clip's tempo, its beats on the clip's phase."""
    from danceanyway.data.motionmind import MUSIC_RATE, carried_track, carrier_songs
    from danceanyway.metrics.beat import music_beats_from_audio
    import soundfile as sf

    song = click_track(tmp_path / "carrier.wav", seconds=20.0, bpm=100.0)
    (carrier,) = carrier_songs([(song, 1.0)])
    assert carrier.bpm == pytest.approx(100.0, rel=0.03)
    track = carried_track(carrier, bpm=120.0, first=0.3, seconds=10.0)
    assert track.shape == (10 * MUSIC_RATE,)
    sf.write(tmp_path / "carried.wav", track, MUSIC_RATE)
    beats = music_beats_from_audio(tmp_path / "carried.wav", fps=60) / 60.0
    assert np.median(np.diff(beats)) == pytest.approx(0.5, abs=0.03)
    off = np.abs((beats - 0.3 + 0.25) % 0.5 - 0.25)
    assert np.median(off) < 0.04


def test_genre_vectors_learn_faster_and_only_own_songs_hide_their_genre():
    from danceanyway.training.config import GENRE_LR_SCALE
    from danceanyway.training.loop import StageTrainer

    net = DanceAnyWayModel(ModelConfig.preset("tiny").replace(genres=len(GENRES))).rps
    groups = StageTrainer.param_groups(None, net, 1e-3)
    assert [g["lr"] for g in groups] == [1e-3, 1e-3 * GENRE_LR_SCALE]
    assert sum(p.numel() for p in groups[1]["params"]) == sum(
        p.numel() for n, p in net.named_parameters() if n.startswith("genre"))

    class Fake:
        model_config = ModelConfig.preset("tiny").replace(genres=len(GENRES))
        bare = {"rps": net.train()}
        noise_gen = torch.Generator().manual_seed(0)

    batch = {"genre": torch.full((4000,), 3), "own_music": torch.arange(4000) % 2 == 0}
    genre = StageTrainer.genre_input(Fake(), batch)
    hidden = genre == AUTO
    assert not hidden[1::2].any() and 0.15 < hidden[::2].float().mean() < 0.25
