# Inverse modeling: detection, events, ST-DBSCAN, fusion, motion (cavebank.events).
detection:
  lag: 10              # smoothed z-score window, samples of one sensor
  threshold: 3.0       # moving standard deviations
  influence: 0.3       # signals enter the baseline with this weight (0 gets stuck:
                       # after lag signals in a row the window is constant, std 0)
  event_gap_s: 1.5     # activated samples closer in time than this form one event
  dt_s: 0.1            # rows of B(E), the bank's time step
clustering:
  eps1_m: 2.5          # ST-DBSCAN spatial radius (sensors are 1 m apart)
  eps2_s: 1.0          # ST-DBSCAN temporal radius
  min_samples: 4       # neighbours, the point included, of a core point
fusion:
  # Cluster fusion: clusters of one event whose time spans overlap or lie closer than
  # this belong to one object (its nose gear on the along line, its main gear on the
  # perpendicular line, a tug and the aircraft it pulls).
  cluster_gap_s: 2.0
  # Event fusion: consecutive events closer than this, where a sensor active at the end
  # of the first is among the first activated of the second, are one object that stopped
  # (a stopped object sends only heartbeats, 60 s apart).
  event_gap_s: 75.0
  edge_window_s: 2.0
  # Fragment fusion: consecutive events closer than this (or overlapping) of which one
  # has no activated sample on the perpendicular line are one pass. Every pass crosses
  # that line; such an event is a run of along-line sensors activated apart from the rest
  # of its pass (on the two-year default world 91 % of them share their movement with
  # another event, a median 3.5 s away; they were 8.1 % of the training days' events and
  # could only be missed by the matching). Chosen on the training days (before
  # 2025-03-14, 24,990 events, inverse version 2's events against the movement log) by
  # fusions into the right movement less fusions into another: 4 s 1,003 - 79, 8 s
  # 1,530 - 121, 15 s 1,599 - 150, 20 s 1,620 - 161, 30 s 1,658 - 176, 45 s
  # 1,679 - 218, 60 s 1,658 - 251 (docs/measurements.md, "Fragments of a pass").
  fragment_gap_s: 30.0
motion:
  min_along_sensors: 6     # fewer activated along-line sensors: motion unknown
  min_kendall_tau: 0.8     # weaker monotone order of onsets: direction unknown
  max_angle_ci_deg: 4.0    # wider 95 % interval of the angle fit: angle unknown
  dipole_height_m: 0.8     # nose wheel above the sensor: 0.5 m axle + 0.3 m burial
  nose_half_spacing_m: 0.3 # twin nose wheels at +- 0.75 x dual spacing / 2 (A320 0.30)
  pass_search_m: 2.5       # the nose pass: strongest reading this far after the onset
  pass_window_m: 3.0       # ... its field integrated over this much travel either side
  weight_ref_nT_m: 300.0   # passes with a weaker integral weigh less in the angle fit
sequence:
  max_tokens: 192      # activated samples kept (evenly in time) as the event's sequence
