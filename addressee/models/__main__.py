"""`python -m addressee.models import-xae DIR OUT [variant=xae|iae|<ablation>] [overrides…]` and
`python -m addressee.models export-xae RUN DIR`: the follow-up code's saved sub-networks as one of our run
folders (which `estimate`, `export`, `explain` and `StreamingEstimator.from_run` take), and back (docs/models.md)."""

from __future__ import annotations

import argparse

from addressee.errors import AddresseeError, exit_on_error


@exit_on_error
def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m addressee.models", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    imp = commands.add_parser("import-xae", help="a folder of the XAE code's *_model.pth files → a run folder")
    imp.add_argument(
        "folder",
        metavar="DIR",
        help="face_net_model.pth, pose_net_model.pth, post_fusion_net_model.pth "
        "(and self_attention_net_model.pth for models with the face-versus-pose attention)",
    )
    imp.add_argument("out", metavar="OUT", help="the run folder to write (config.yaml + weights.pt)")
    imp.add_argument(
        "settings",
        nargs="*",
        metavar="KEY=VALUE",
        help="variant=xae (default), iae or an ablation (no_vit, no_fvp, no_gru, vit_only, fvp_only, "
        "gru_only); then any Hydra overrides, e.g. model.temporal.initial_state=random",
    )
    imp.add_argument("--fresh-merge", action="store_true",
                     help="leave the modality attention freshly initialised, as the XAE code's statistics script "
                     "scored XAE (it never loads self_attention_net_model.pth)")  # fmt: skip
    exp = commands.add_parser("export-xae", help="a composed model's run folder → the XAE code's *_model.pth files")
    exp.add_argument("run", metavar="RUN", help="a run folder, runs:/<id> or models:/<name>/<version>")
    exp.add_argument("folder", metavar="DIR", help="where to write the files")
    args = parser.parse_args(argv)

    from addressee.models import xae_checkpoints

    if args.command == "import-xae":
        variant, overrides = "xae", []
        for setting in args.settings:
            if "=" not in setting:
                raise AddresseeError(setting, "is not KEY=VALUE (variant=xae, or a Hydra override)")
            if setting.startswith("variant="):
                variant = setting.split("=", 1)[1]
            else:
                overrides.append(setting)
        out = xae_checkpoints.import_checkpoints(args.folder, args.out, variant, overrides, args.fresh_merge)
        fresh = " (modality attention left freshly initialised)" if args.fresh_merge else ""
        print(f"imported {args.folder} as the {variant} model{fresh} → {out} (config.yaml, weights.pt)")
        return
    from addressee.models.loading import load_network

    net = load_network(args.run)
    if net.run is None or not hasattr(net.fusion, "merge"):
        raise AddresseeError(args.run, "is not a composed model's run (the 2023 model has no XAE-code layout)")
    written = xae_checkpoints.export_checkpoints(net, args.folder)
    print(f"wrote {', '.join(p.name for p in written)} into {args.folder}")


if __name__ == "__main__":
    main()
