"""The paper's perceptual study (§5.4, appendix B) as a web app: create, serve, results.

- :func:`~danceanyway.study.manifest.create_study` picks the songs, checks every method has a
  dance for each, and writes the blinded media (one viewer page per dance, opaque ids) and the
  manifest into ``STUDY/``;
- :mod:`danceanyway.study.app` serves it (Starlette + uvicorn, the optional extra
  ``danceanyway[study]``), storing every answer in SQLite (:mod:`danceanyway.study.store`);
- :mod:`danceanyway.study.results` turns the answers into the paper's table, Fig. 6 and paired
  tests.
"""
