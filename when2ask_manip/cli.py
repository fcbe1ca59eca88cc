"""The `when2ask-manip` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _demo(args: argparse.Namespace) -> int:
    from when2ask_manip.demo import DemoConfig, format_table, run_demo

    summary = run_demo(DemoConfig(episodes=args.episodes, seed=args.seed, out_dir=args.out_dir,
                                  video=not args.no_video))
    print(format_table(summary))
    print(f"results: {args.out_dir / 'results.json'}")
    if summary["video"]:
        print(f"video:   {summary['video']}")
    return 0


def _render_scene(args: argparse.Namespace) -> int:
    import imageio.v2 as imageio

    from when2ask_manip.env import PickPlaceEnv

    env = PickPlaceEnv(split=args.split, spec_index=args.spec_index, use_depth=False,
                       render_mode="rgb_array", render_width=args.width,
                       render_height=args.height)
    env.reset(seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(args.out, env.render_camera(args.camera))
    env.close()
    print(f"wrote {args.out}")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not a positive int")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="when2ask-manip", description=(
        "Mobile Pick&Place on MuJoCo where a robot learns when to ask an LLM planner."))
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="run the actor on held-out episodes; table, json, video")
    demo.add_argument("--episodes", type=_positive_int, default=5, help="test episodes (5)")
    demo.add_argument("--seed", type=int, default=0, help="reset seed of the first episode")
    demo.add_argument("--out-dir", type=Path, default=Path("results/demo"))
    demo.add_argument("--no-video", action="store_true", help="skip the mp4 of episode 0")
    demo.set_defaults(func=_demo)

    scene = sub.add_parser("render-scene", help="save an RGB picture of an episode's scene")
    scene.add_argument("--split", default="test", choices=["train", "test"])
    scene.add_argument("--spec-index", type=int, default=0)
    scene.add_argument("--seed", type=int, default=0)
    scene.add_argument("--camera", default="third_person",
                       choices=["third_person", "overhead", "head_depth"])
    scene.add_argument("--width", type=_positive_int, default=960)
    scene.add_argument("--height", type=_positive_int, default=720)
    scene.add_argument("--out", type=Path, default=Path("results/scene.png"))
    scene.set_defaults(func=_render_scene)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:  # bad input: one clear line, no traceback
        print(f"when2ask-manip {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["build_parser", "main"]
