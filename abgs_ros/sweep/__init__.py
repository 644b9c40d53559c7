"""``abgs sweep``: parameter grids and Monte Carlo studies over many in-process runs.

The parts, a module per concept (docs/design.md section 13):

* :mod:`.spec`: the SPEC file, validated, and the runs it names (each with its key,
  a hash of its full parameter set);
* :mod:`.worker`: one run in a worker process (configuration, simulation, metrics),
  the same code path for ``abgs sweep`` and ``abgs compare``;
* :mod:`.executors`: the runs on this process, a local process pool or a Dask cluster,
  results as they finish;
* :mod:`.table`: the Parquet table, written as runs finish (part files renamed into
  place) and compacted at the end; what is done already, for a resumed sweep;
* :mod:`.summary`: summary.md and its figures;
* :mod:`.progress`: the progress bar (a terminal) or plain lines (CI, a pipe);
* :mod:`.command`: the command itself.
"""
