"""Report pipelines: documents assembled from result files (the library computes, these write).

* :mod:`sledmj.reports.fit` -- the fitting report (``python -m sledmj.fit --report DIR``),
  one function per section.
"""
