"""The `orncbf` command, assembled above the layers it runs.

The library's own commands live in `orncbf.cli`, the Ray programs' in `pipelines/`, the
model server's in `services/`; `orncbf_cli.main` puts them under one parser, so the
library never imports (or names) the layers built on it. The quickstart is here too: it
drives every layer in turn, and its specs ship inside this package (`quickstart_specs/`).
"""
