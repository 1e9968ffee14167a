"""Monte Carlo sweeps on Dask: run_sweep, load_sweep (the layer above report/)."""
