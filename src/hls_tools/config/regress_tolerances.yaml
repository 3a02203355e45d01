# Tolerances of `hls regress` (hls_tools.regress): how far each metric of metrics.json may
# move from its baseline before a run counts as a regression. Copy this file to start your
# own (`hls regress --default-tolerances > tolerances.yaml`), or write one that starts from it
# (`extends: default`) and changes a few entries. docs/regression.md explains the format.
#
# Per metric: abs and/or rel give the bound abs + rel * |baseline| (abs: 0 alone is an exact
# match); worse is the direction that counts against the candidate: higher, lower, either
# (any change), magnitude (a signed error growing in size); ignore skips a metric.
#
# The bounds are for runs of the lockstep graph (hls run), which are deterministic: a
# scenario run twice gives the same bag. They leave room for a reference whose arrival can
# shift by a few control periods (a Float64 set point from another process): a step that
# comes 1 ms later moves the response in time, not its shape, so shape metrics are tight
# (overshoot to 0.05 percentage points, errors to 0.3 um = 3 encoder counts, integrals and
# currents to 3 %) and times get a millisecond or two. Runs in real time, on the wall clock,
# differ from run to run: widen the bounds for them.
version: 1
# A metric with no entry here: report (shown in the table with no verdict, never failing)
# or exact (it must equal the baseline's value).
unlisted: report
# A change for the better beyond the bound: pass (shown as improved) or fail (the baseline
# is out of date and should be written again).
improvement: pass
metrics:
  # Step response (src/hls_tools/README.md, "Reports", defines each metric).
  step_size_m: {abs: 1.0e-9, worse: either}
  step_start_s: {abs: 2.0e-3, worse: either}
  final_reference_m: {abs: 1.0e-9, worse: either}
  overshoot_pct: {abs: 0.05, worse: higher}
  overshoot_m: {abs: 5.0e-7, worse: higher}
  settling_time_s: {abs: 2.0e-3, rel: 0.05, worse: higher}
  rise_time_s: {abs: 1.0e-3, rel: 0.05, worse: higher}
  time_within_tolerance_s: {abs: 2.0e-3, rel: 0.05, worse: higher}
  steady_state_error_m: {abs: 3.0e-7, worse: magnitude}
  final_position_m: {abs: 3.0e-7, worse: either}
  residual_error_counts: {abs: 3, worse: magnitude}
  iae: {abs: 1.0e-9, rel: 0.03, worse: higher}
  # Options of the metrics echoed into metrics.json, not results.
  settling_band: ignore
  tolerance_m: ignore
  breakaway_window_s: ignore
  # Tracking of a moving reference (ramp, sine).
  motion_start_s: {abs: 2.0e-3, worse: either}
  motion_end_s: {abs: 2.0e-3, worse: either}
  analysis_start_s: {abs: 2.0e-3, worse: either}
  analysis_end_s: {abs: 2.0e-3, worse: either}
  reference_speed_m_s: {abs: 1.0e-12, rel: 1.0e-6, worse: either}
  tracking_error_p2p_m: {abs: 3.0e-7, rel: 0.10, worse: higher}
  tracking_error_rms_m: {abs: 3.0e-7, rel: 0.10, worse: higher}
  tracking_error_mean_m: {abs: 3.0e-7, rel: 0.10, worse: magnitude}
  tracking_error_max_abs_m: {abs: 3.0e-7, rel: 0.10, worse: higher}
  stick_slip_events: {abs: 1, worse: higher}
  dominant_frequency_rad_s: {abs: 1.0, rel: 0.10, worse: either}
  # Motor current.
  peak_current_a: {abs: 1.0e-3, rel: 0.03, worse: magnitude}
  peak_current_time_s: {abs: 2.0e-3, worse: either}
  breakaway_peak_current_a: {abs: 1.0e-3, rel: 0.03, worse: magnitude}
  breakaway_peak_time_s: {abs: 2.0e-3, worse: either}
  rms_current_a: {abs: 1.0e-3, rel: 0.03, worse: higher}
  hold_current_p2p_a: {abs: 0.01, rel: 0.10, worse: higher}
  # How a run ends at rest: settled into the band, stuck outside it, or hunting around it.
  positioning_state: {abs: 0, worse: either}    # a state: any change fails
  settled: {abs: 0, worse: lower}               # settled -> not settled fails
  hunting: {abs: 0, worse: higher}              # not hunting -> hunting fails
  hunting_reversals: {abs: 2, worse: higher}
  hunting_amplitude_m: {abs: 3.0e-7, rel: 0.20, worse: higher}
  hunting_period_s: {abs: 5.0e-3, rel: 0.20, worse: either}
  final_error_m: {abs: 3.0e-7, worse: magnitude}
  hold_error_max_abs_m: {abs: 3.0e-7, rel: 0.10, worse: higher}
  # The run itself: a lockstep run of the same scenario has the same samples.
  n_samples: {abs: 0, worse: either}
  duration_s: {abs: 1.0e-9, worse: either}
  n_sim_steps: {abs: 0, worse: either}
  n_controller_updates: {abs: 0, worse: either}
  loop_periods_due: {abs: 0, rel: 0.01, worse: either}
  loop_missed_periods: {abs: 10, rel: 0.5, worse: higher}
# hls regress --signals: the largest difference allowed between the traces, sample by sample.
signals:
  position_m: {abs: 1.0e-6}
  reference_m: {abs: 1.0e-9}
  current_a: {abs: 0.05}
