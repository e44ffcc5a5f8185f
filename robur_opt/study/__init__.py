"""The reproducible multi-speed study: per speed, run and folding setting, a GA run, its best members
polished by the best-sinusoid NLP, the free-joint OCP from the best polished sinusoids, and (optionally) the
mechanism in the loop; resumable stage by stage, run on a process pool or a Dask cluster."""
