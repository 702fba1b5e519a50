"""Analysis and figures: read results (datasets, run directories), never kernel internals.

* :mod:`~kitetow.analysis.evaluation`: evaluate a run's learned, distilled, mixed and baseline
  policies on the same test episodes; snapshot selection; the distilled table's files;
* :mod:`~kitetow.analysis.policy`: occupancy, the (beta_{t-1}, psi_t) visit map, lagged
  correlations, time at the maximum attack angle;
* :mod:`~kitetow.analysis.figures`: one function per figure (data in, Figure out);
* :mod:`~kitetow.analysis.animation`: a GIF of one flight (kite, tether, vehicle, tails, clock);
* :mod:`~kitetow.analysis.wind`: profiles of the wind for the report;
* :mod:`~kitetow.analysis.report`: ``report.md`` and a self-contained ``report.html``;
* :mod:`~kitetow.analysis.reproduce`: the one-command pipeline (``kitetow reproduce``): its
  scales, steps, numbers, figures and report text, one module each;
* :mod:`~kitetow.analysis.trajectory`: the figure of a single fixed-control flight.
"""
