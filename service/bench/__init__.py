"""Benchmarks of the served search, and the synthetic scenes they run on.

- :mod:`.benchmark`: every detector backend, foveated and full, timed from the image bytes.
- :mod:`.scenes`: large labelled scenes (one real face in a large real background), made of
  :mod:`.backgrounds` and a face pasted by :mod:`.face_paste`.
- :mod:`.plots`: the benchmark's figure; :mod:`.commands` and :mod:`.scenes_commands`:
  ``digital-eye benchmark / summarize-benchmark / plot-benchmark`` and ``digital-eye scenes``.
"""
