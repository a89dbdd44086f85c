"""The build report's defaults that the command line states and the report's sections use.

Light on purpose (no matplotlib, no CasADi): ``rftc build --help`` prints them, and the
sections that use them (``rftc.reporting.robustness``) load the figures' stack.
"""

from __future__ import annotations

#: encoder zero offsets per row of the sensor-robustness section (``--sensor-realisations``)
REALISATIONS = 8
