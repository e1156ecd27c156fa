"""The reusable sweep engine: a sweep file (spec), the classifier, Dask execution, the run store,
the result cube, power-law fits and queries. Knows nothing of this paper's studies."""
