#!/usr/bin/env python3
"""Writes a blueprint (.rbl, application id rigscope) that shows a saved
stepped-sine view's Loops panels and one channel's FRF panels side by
side, for .ci/view_check.py --blueprint: the default layout keeps them in
tabs, and the viewer (a canvas) offers no tab to click by name.

Usage: loops_blueprint.py OUT.rbl [CHANNEL]   (CHANNEL default x_rel)
"""

import sys

import rerun.blueprint as rrb


def main():
    out = sys.argv[1]
    ch = sys.argv[2] if len(sys.argv) > 2 else "x_rel"
    view = lambda name, root: rrb.Spatial2DView(name=name, origin="/", contents=[f"{root}/**"])
    bp = rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                view("damper loops: force against relative displacement", "/loops/force_displacement"),
                view("damper loops: force against relative velocity", "/loops/force_velocity"),
            ),
            rrb.Horizontal(
                view(f"FRF {ch}: magnitude, dB, steps in magenta", f"/frf/{ch}/magnitude"),
                view(f"FRF {ch}: phase, degrees", f"/frf/{ch}/phase"),
            ),
        ),
        auto_views=False,
    )
    bp.save("rigscope", out)


if __name__ == "__main__":
    main()
