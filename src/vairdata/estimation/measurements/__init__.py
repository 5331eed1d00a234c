"""Measurement units of the filter (PX4 EKF2's aid sources): one module per source.

Each unit writes its innovation ``y``, Jacobian ``H`` and noise ``R`` for the finite
components of one sample into the filter's scratch (:class:`~vairdata.estimation.layout.Work`)
and returns how many it wrote; :func:`vairdata.estimation.update.apply_group` then gates
and applies any of them alike (Joseph form, consider/partial gains, divergence recovery).

- :mod:`.velocity`: the INS velocity (Eq. 19), with the INS velocity-error states;
- :mod:`.specific_force`: the accelerometers (Eq. 12-14, 19) through the ADB, with the
  accelerometer bias and the aerodynamic-error states.
"""
