"""Film-scale bakes: behaviour pass, face pass on Dask, Zarr store (``crowdface bake``)."""
