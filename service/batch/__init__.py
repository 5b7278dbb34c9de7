"""Batch detection over files, folders and globs: ``digital-eye detect PATH... --out FILE``.

One JSON line per image, in the HTTP answer's schema (:class:`~service.api.schemas.DetectResponse`)
plus its ``path``, or ``{"path", "error": {"code", "message"}}`` for an image that failed; a
re-run resumes after the lines already written. Run on local processes (``--jobs N``) or on a
Dask cluster (``--engine dask``, the optional extra ``digital-eye[dask]``).

- :mod:`.inputs`: PATH arguments to the list of image files.
- :mod:`.job`: one image to one line (the backend loaded once per worker process).
- :mod:`.results`: the JSON-lines file: what is done already, appending, the summary.
- :mod:`.engines`: the local process pool and the Dask engine.
- :mod:`.commands`: the ``detect`` command (one image as before, many with ``--out``).
"""
