"""The RQ runtime: job entry points (`jobs`), worker classes (`rq_worker`), fan-out over
workers (`fanout`), queue and worker settings (`settings`) and the content-addressed cache of
graphs, matrix columns, legs and fields (`cache`, Redis or memory).

The pure core (`driftfleet.workers.planning`, `driftfleet.workers.assignment`,
`driftfleet.workers.errors`) never imports this package; the pipeline
(`driftfleet.workers.pipeline`) uses only `cache`'s store interface.
"""
