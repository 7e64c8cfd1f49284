"""Plotting styles derive from the registry's axes (issue 38): no table of names."""

from skytwin.experiments.figures.plotting import LINE_BY_SHIELD, MARKER_BY_ALGO, style
from skytwin.methods import METHODS, paired


def test_a_dt_pair_shares_its_colour_and_differs_in_line_and_every_family_has_its_own():
    for a, b in paired("shield", "twin", "snapshot"):
        sa, sb = style(a), style(b)
        assert sa["color"] == sb["color"] and sa["ls"] != sb["ls"], (a, b)
    learned = [n for n, m in METHODS.items() if m.learned]
    looks = {(str(style(n)["color"]), style(n)["ls"], style(n)["marker"]) for n in learned}
    assert len(looks) == len(learned)  # no two learned methods drawn alike
    for name in learned:
        m, st = METHODS[name], style(name)
        assert st["ls"] == LINE_BY_SHIELD[m.shield] and st["marker"] == MARKER_BY_ALGO[m.algo]
    assert style("dt-td3")["label"] == "DT-assisted SATD3TD (dt-td3)"
    assert style("ddpg")["label"] == "SADDPG without DT (ddpg)"
    assert style("no-such-method")["color"] == "0.5"
