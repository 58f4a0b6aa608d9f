# A check world nothing was tuned on: noisier sensors (white noise x3, gain and
# orientation errors x2, twice the spikes), 120 days of another seed.
base: default.yaml
name: check-noisy
start_date: 2024-03-01
days: 120
seed: 515151
sensors:
  noise_nT: 9.0
  gain_sd: 0.06
  orientation_sd_deg: 4.0
  spike_rate_per_day: 4.0
