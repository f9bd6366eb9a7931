"""Self-describing model checkpoints: a directory of safetensors and JSON, nothing pickled.

One concept per module; import from the module (this package imports nothing, so that
the torch-free parts, `records` and `source`, stay torch-free):

- `format`: the directory layout, the format version, what a manifest may list;
- `records`: the manifest's typed records (robot, patch, observation, dataset, files), no torch;
- `margin`: the calibrated safety margin δ and its certificate, no torch;
- `manifest`: `TrainingRecord` (what a writer says) and `CheckpointManifest` (verified, typed);
- `weights`, `training_state`: tensors and the optimizer's resume state as files;
- `write`, `read`, `load`: atomic writes, verified reads, the model rebuilt from a manifest;
- `source`: files under a path or URL, read with a size cap (fsspec for remote URLs);
- `trust`: pins, the transport, the registry's record of a checkpoint;
- `cache`: the private directory remote checkpoints are downloaded to;
- `registry`, `publish`: `index.json` and references to its entries, and publishing into it;
- `fetch`: a verified local copy of a checkpoint from a path, a URL or a registry reference.

A randomly initialised checkpoint for tests and benchmarks is test code:
`tests/orncbf/untrained_checkpoints.py`.

Imports point one way: format ← records ← margin ← manifest ← read ← write, load; source ← registry
← fetch; trust ← registry, fetch; registry ← publish.
"""
