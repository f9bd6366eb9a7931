"""The weights payload's format, declared once: the model writes it (`CBFModel.to_payload`),
the runtime reads it (`orncbf.runtime.payload`) and the HTTP schema names it
(`schemas.serving.WeightsResponse`).

Plain `typing` and constants, so the numpy-only runtime can import it. The `Literal`
types are the definitions; the constants are read off them, so a new version or output
changes one line.
"""

from __future__ import annotations

from typing import Final, Literal, get_args

PayloadFormat = Literal["orncbf.main_network/v1"]
Activation = Literal["sine"]  # every hidden layer: a ← sin(W a + b), SIREN's ω0 folded into W, b
Output = Literal["linear", "softplus"]

FORMAT: Final[str] = get_args(PayloadFormat)[0]
ACTIVATION: Final[str] = get_args(Activation)[0]
OUTPUTS: Final[tuple[str, ...]] = get_args(Output)
# orn: h = d̂ − softplus(z) (the residual is ≥ 0, paper eq. 16); on: h = z.
OUTPUT_OF_VARIANT: Final[dict[str, Output]] = {"orn": "softplus", "on": "linear"}
