"""`orncbf checkpoints pull|publish|list`: move verified checkpoints around.

pull URI --to DIR        download a checkpoint (path, https, fsspec; or a registry
                         reference REGISTRY[#NAME[@VERSION|@sha256:ID]]) and verify it. DIR must
                         be new or empty; manifest names that would land outside it are refused.
                         --sha256 ID pins the checkpoint; plain http:// needs --allow-http.
publish CKPT --registry DIR --name NAME [--version V]
                         copy a verified checkpoint into a registry folder and index it
list REGISTRY            print the registry's index (JSON)
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    pull = actions.add_parser("pull", help="download and verify a checkpoint", description=__doc__)
    pull.add_argument("uri", help="checkpoint directory, http(s):// URL or fsspec URL (s3://bucket/run/best)")
    pull.add_argument("--to", required=True, type=Path, help="new or empty directory to write the checkpoint to")
    pull.add_argument("--sha256", help="refuse the checkpoint unless its id (manifest sha256) is this (a pin)")
    pull.add_argument("--allow-http", action="store_true", help="accept plain http:// (nothing protects it in transit)")
    publish = actions.add_parser("publish", help="copy a checkpoint into a registry folder and index it")
    publish.add_argument("checkpoint", type=Path, help="a checkpoint directory (e.g. runs/x/best)")
    publish.add_argument("--registry", required=True, type=Path, help="registry folder (created if missing)")
    publish.add_argument("--name", required=True, help="entry name, e.g. dubins-orn")
    publish.add_argument("--version", default=None, help="default: the checkpoint's creation time (UTC)")
    listing = actions.add_parser("list", help="print a registry's index as JSON")
    listing.add_argument("registry", help="registry folder or URL")
    listing.add_argument("--allow-http", action="store_true", help="accept a plain http:// registry URL")


def run(args: argparse.Namespace) -> int:
    import json

    from orncbf.checkpoints import registry
    from orncbf.checkpoints.publish import publish

    if args.action == "publish":
        entry = publish(args.checkpoint, args.registry, args.name, args.version)
        print(f"{args.registry}/{entry['path']}: published {entry['name']}@{entry['version']}")
        return 0
    if args.action == "list":
        from orncbf.checkpoints.trust import check_transport

        check_transport(args.registry, args.allow_http)
        print(json.dumps(registry.read_index(args.registry), indent=2, sort_keys=True))
        return 0
    from orncbf.checkpoints.fetch import pull_checkpoint
    from orncbf.checkpoints.read import read_manifest

    directory = pull_checkpoint(args.uri, args.to, expected_sha256=args.sha256, allow_http=args.allow_http)
    _, manifest, files = read_manifest(directory)
    size = sum(len(data) for data in files.values())
    print(f"{directory}: checkpoint {manifest.manifest_sha256[:12]}, {len(files)} files, {size} bytes, verified")
    return 0
