"""The library's own commands (`orncbf solve`, `calibrate`, `plot`, `checkpoints`).

Each module has `add_arguments(parser)` and `run(args) -> int`. The `orncbf` command that
puts them beside the pipelines' and the services' commands is `orncbf_cli`, above every
layer: nothing here imports it, `pipelines/` or `services/`.
"""
