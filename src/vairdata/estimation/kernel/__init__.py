"""Compiled (numba) advanced-VAD filter kernel.

- :mod:`.aero_program`: a vehicle's ADB flattened into a register program evaluated in
  nopython mode (values and analytic derivatives, Eq. 24-28).
- :mod:`.ekf`: the prediction and update of :class:`vairdata.estimation.vad_ekf.VadEkf`
  in nopython mode; :func:`.ekf.run_ekf_fast` has the signature of
  :func:`vairdata.estimation.vad_ekf.run_ekf`.
- :mod:`.baseline`: FilterPy's ``ExtendedKalmanFilter`` driven with exactly our model.

Importing this package imports numba (about half a second): keep it out of import paths
that must stay fast (``vairdata --help``).
"""
