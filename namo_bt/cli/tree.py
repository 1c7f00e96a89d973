"""`namo-bt tree FILE`: print a mission tree (unicode or ascii) and render it to SVG/PNG.

FILE is a tree file or the name of a built-in tree (``mission``). Substitution options show which
implementation each leaf would get; ``--keys`` lists the blackboard keys.
"""

from __future__ import annotations

import argparse

from namo_bt.bt.keys import describe_keys
from namo_bt.bt.loader import load_tree
from namo_bt.bt.registry import tree_nodes_model_xml
from namo_bt.bt.render import png_tree, text_tree, write_svg
from namo_bt.bt.substitution import Substitution, from_swaps, load_rules
from namo_bt.nodes import default_registry


def add_substitution_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--substitute", metavar="RULES.yaml", help="YAML leaf substitution rules")
    parser.add_argument("--swap", action="append", metavar="NODE=IMPL",
                        help="swap leaves matching NODE (type, name or path glob) to implementation IMPL")


def substitution_from_args(args: argparse.Namespace) -> Substitution:
    subst = load_rules(args.substitute) if getattr(args, "substitute", None) else Substitution()
    return subst.extend(from_swaps(getattr(args, "swap", None)))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="tree file (BT.CPP v4 XML) or built-in tree name")
    parser.add_argument("--ascii", action="store_true", help="ASCII instead of unicode")
    parser.add_argument("--svg", metavar="OUT", help="write an SVG image")
    parser.add_argument("--png", metavar="OUT", help="write a PNG image")
    parser.add_argument("--impl", action="store_true", help="show each leaf's implementation")
    parser.add_argument("--keys", action="store_true", help="also list the blackboard keys")
    parser.add_argument("--model", action="store_true",
                        help="also print the <TreeNodesModel> of the custom nodes the tree uses (for Groot2)")
    add_substitution_arguments(parser)


def run(args: argparse.Namespace) -> int:
    registry = default_registry()
    tree = load_tree(args.file, registry, substitution=substitution_from_args(args))
    print(text_tree(tree.nodes, ascii_only=args.ascii, show_impl=args.impl or bool(args.swap or args.substitute)))
    title = f"{tree.file} ({tree.main_tree})"
    if args.svg:
        write_svg(tree.nodes, args.svg, title=title)
        print(f"wrote {args.svg}")
    if args.png:
        png_tree(tree.nodes, args.png, title=title)
        print(f"wrote {args.png}")
    if args.model:
        used = list(dict.fromkeys(n.node_id for n in tree.nodes if n.category != "builtin"
                                  or n.node_id in ("RateLimitedReplan", "ForEachRelocation", "ForEachSegment",
                                                    "IsOnSegmentFace")))
        print("\n" + tree_nodes_model_xml(registry, used, subtrees=tree.subtree_models))
    if args.keys:
        print("\nblackboard keys:\n" + describe_keys())
    return 0
