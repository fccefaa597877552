"""The paper's experiments (Section IV, Figs. 3–6) as scenarios, and their table.

Each experiment is the paper scenario with a controller, a delay pair and a ΔT.
Figs. 3–6 are at ΔT = 10 ms; every experiment is also run at 1 ms, and the
delayed ones in both delay orders (the paper's text says Tf/Tb = 0.2/0.3 s,
its captions 0.3/0.2 s).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from ..scenario import Scenario


@dataclass(frozen=True)
class Experiment:
    label: str        #: e.g. "Fig. 6"
    controller: str
    tf_s: float
    tb_s: float
    dt_s: float

    @property
    def slug(self) -> str:
        """A file name for the run, e.g. ``fig6-ptdpc-deriv-tf200-tb300-dt10ms``."""
        label = self.label.lower().replace(".", "").replace(" ", "").replace("[5]", "ref5")
        return (f"{label}-{self.controller}-tf{self.tf_s * 1e3:.0f}-tb{self.tb_s * 1e3:.0f}"
                f"-dt{self.dt_s * 1e3:g}ms")

    def scenario(self, base: Scenario) -> Scenario:
        return base.with_overrides({"controller.name": self.controller, "delay.tf_s": self.tf_s,
                                    "delay.tb_s": self.tb_s, "timing.dt_s": self.dt_s})


def experiments(dts: Iterable[float] = (0.01, 0.001)) -> list[Experiment]:
    out = []
    for dt in dts:
        out.append(Experiment("Fig. 3", "none", 0.0, 0.0, dt))
        for tf, tb in ((0.2, 0.3), (0.3, 0.2)):
            out.append(Experiment("Fig. 4", "none", tf, tb, dt))
            out.append(Experiment("[5]", "tdpa", tf, tb, dt))
            out.append(Experiment("Fig. 5", "ptdpc", tf, tb, dt))
            out.append(Experiment("Fig. 6", "ptdpc-deriv", tf, tb, dt))
    return out


_COLUMNS = (
    ("paper", lambda e, m: e.label),
    ("controller", lambda e, m: e.controller),
    ("Tf/Tb s", lambda e, m: f"{e.tf_s:g}/{e.tb_s:g}"),
    ("ΔT ms", lambda e, m: f"{e.dt_s * 1e3:g}"),
    ("stable", lambda e, m: "yes" if m["stable"] else "NO"),
    ("min W⁺ J", lambda e, m: f"{m['min_W_J']:.4f}"),
    ("min W_true J", lambda e, m: f"{m['min_W_true_J']:.4f}"),
    ("min E_cont J", lambda e, m: f"{m['min_E_cont_J']:.4f}"),
    ("final E_cont J", lambda e, m: f"{m['final_E_cont_J']:.4f}"),
    ("rms track m/s", lambda e, m: f"{m['rms_track_mps']:.4f}"),
    ("rms f̂ err N (t≥5 s)", lambda e, m: f"{m['rms_f_pred_N']:.4f} ({m['rms_f_pred_settled_N']:.4f})"),
    ("peak f_PC N", lambda e, m: f"{m['peak_f_pc_N']:.3f}"),
    ("peak v_PC m/s", lambda e, m: f"{m['peak_v_pc_mps']:.3f}"),
    ("PC ticks", lambda e, m: str(m["pc_activations"])),
    ("case 6", lambda e, m: str(m["case_counts"]["6"])),
)


def table(rows: list[tuple[Experiment, dict[str, Any]]], *, markdown: bool) -> str:
    """One table of all experiments: Markdown, or aligned plain text."""
    head = [name for name, _ in _COLUMNS]
    body = [[fmt(e, m) for _, fmt in _COLUMNS] for e, m in rows]
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(head)]
    fmt_row = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()  # noqa: E731
    return "\n".join([fmt_row(head), fmt_row(["-" * w for w in widths])] + [fmt_row(r) for r in body])
