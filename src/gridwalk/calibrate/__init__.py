"""Calibration: from one short measured run on the real floor to a calibrated robot profile.

- `runplan`: the calibration run (forward x N, stand, turn left x K, stand, turn right x K) as a run folder
  whose plan has no map route;
- `fit`: the measured distances and angles -> per-call figures, whole call counts, residuals, and a calibrated
  copy of the profile;
- `trials`: a table of real trials in the paper's Fig. 6 form -> a recommended multiplier with its confidence
  (exact binomial intervals, and a distance model when end-point errors were measured);
- `twinfit`: the twin (issue G's `gridwalk.sim`) fitted to the measured per-call figures: sensitivity study,
  identifiable parameters, bounded least squares, what no plausible twin reaches;
- `fig6`: the paper's Fig. 6 predicted with the fitted twin, held out from the fit.

The CLI is `gridwalk calibrate neutral|plan|fit|twin|trials` (`gridwalk.calibrate.cli`). MuJoCo and scipy are
imported only inside the twin functions.
"""
