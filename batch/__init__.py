"""Batch grasp ranking: ``graspq rank MANIFEST --out DIR`` and ``graspq synthesize MESH``.

A manifest lists objects (one JSON object a line, or a directory of meshes). Each
object is one job, or several grasp chunks when it has many grasps to rank; jobs run
on a local process pool or a Dask cluster and call the service's own domain functions,
so an object gives exactly the answer of ``POST /v1/grasps/synthesize`` or
``POST /v1/grasps/rank``. Each finished object is written atomically as Parquet, so a
rerun skips it.

| module | contents |
|---|---|
| ``manifest.py`` | read and validate the manifest; one :class:`ObjectSpec` per object, with its fingerprint |
| ``jobs.py`` | the work one executor task does (one object or one chunk), and its rows |
| ``output.py`` | the Parquet schema and metadata, atomic object files, the completeness check, the summary |
| ``quality_column.py`` | the ``quality`` column's struct type, from the API's quality model |
| ``empty.py`` | why a synthesis found no grasp (a suspect unit, jaws too narrow) |
| ``executors.py`` | a local process pool, or a Dask cluster (``tcp://...`` or ``local:N``) |
| ``progress.py`` | progress on the terminal (rich, laid out for its width), as JSON lines, or none |
| ``interrupt.py`` | Ctrl-C and SIGTERM: a flag the run stops at, cleanly |
| ``trimesh_log.py`` | keeps trimesh's sampling-shortfall notes off the commands' output |
| ``pipeline.py`` | the run: skip what is complete, submit, stream results back, write |
| ``commands.py`` | the ``rank`` and ``synthesize`` subcommands of :mod:`graspq.cli` |
"""
