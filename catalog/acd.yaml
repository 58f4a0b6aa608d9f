# How catalog/aircraft.csv is made from the FAA Aircraft Characteristics Database
# (catalog/faa-acd, AC 150/5300-13B, 2023 release). Read by cavebank.acd;
# rebuild with `make catalog` (or `cavebank catalog build`).
source: catalog/faa-acd/aircraft_characteristics_2023.csv

# Engine classes and aircraft class an airport apron sees.
engine_classes: [Jet, Turboprop]
aircraft_class: Fixed-wing

# Types left out although their geometry is complete: combat aircraft, bombers, jet
# trainers and crop sprayers do not taxi over a civil apron's sensor field.
exclude:
  military_combat: [A10, F15, F16, F18H, F18S, F22, B2, B52]
  military_trainer: [T38, HAWK, TEX2, T34P, CL41]
  agricultural: [AT3T, AT5T, AT6T, AT8T]

# Values in the FAA table that contradict the manufacturers' airport-planning documents.
corrections:
  # The 777-200LR/F shares the 777-200's main gear (Boeing 777 Airplane Characteristics
  # for Airport Planning, D6-58329, sec. 2.1: 42.3 ft); the FAA table's 46.2 ft is wrong.
  B77L: {Main_Gear_Width_ft: 42.3}

# Engine positions are not in the FAA table. The rule (cavebank.acd.engine_layout):
# - Turboprops: engines on the wing, 1 engine in the nose.
# - Jets with 4 engines: on the wing (except the types in rear_mounted).
# - Jets with 2 or 3 engines: on the wing when the wingspan is at least
#   wing_mount_min_span_m or the type is in wing_mounted; otherwise on the rear fuselage.
#   The 3rd engine of a trijet sits on the centreline in the tail.
# - Jets with 1 engine: on top of the fuselage, aft.
# Fractions are of the semi-span (lateral), wheelbase (ahead of the main gear),
# aft length (main gear to tail) and tail height, checked against Airbus and Boeing
# airport-planning drawings of the A320 (5.75 m of 17.05 m semi-span: 0.34), B777 (0.30),
# B747 and A380 (inner 0.37-0.39, outer 0.64-0.66), CRJ-900 (rear, about 2.6 m off axis).
engines:
  wing_mount_min_span_m: 30.0
  wing_mounted: [E170, E75L, E75S, E190, E195, E290, E295, SU95, HDJT]
  rear_mounted: [MD81, MD82, MD83, MD87, MD88, MD90, B721, B722, R721, R722, GLF6, GA6C,
                 GL7T, L29B]
  lateral_fraction:
    jet_wing_2: [0.33]
    jet_wing_4: [0.37, 0.65]
    turboprop_2: [0.31]
    turboprop_4: [0.30, 0.58]
  rear_lateral_per_length: 0.07
  ahead_of_main_gear_per_wheelbase: {jet_wing: 0.25, turboprop: 0.35}
  rear_aft_fraction: 0.6
  # Under-wing jet engines: centre = ground clearance + half the nacelle diameter
  # (A320: 0.56 m clearance under a 2.0 m nacelle, centre about 1.6 m; B777 about 2.4 m).
  jet_wing_clearance_m: 0.6
  height_per_tail_height: {turboprop: 0.40, rear: 0.40, tail: 0.80, nose: 0.25}
  nacelle_diameter_per_span: {Jet: 0.058, Turboprop: 0.045}
  nacelle_diameter_limits_m: [0.5, 3.6]
  nacelle_length_per_diameter: {Jet: 1.7, Turboprop: 3.5}

# cat17: 17 geometric categories, by Ward clustering (scipy) of the standardised
# gear and engine geometry below; numbered 1..17 by increasing mean wingspan.
cat17:
  n_categories: 17
  features: [log_main_gear_width, log_wheelbase, log_wingspan, log_main_wheels,
             n_engines, rear_mounted, log_engine_spread]

# ICAO Aerodrome Reference Code letter by wingspan (Annex 14, Table 1-1): upper bounds, m.
arc_upper_span_m: {A: 15.0, B: 24.0, C: 36.0, D: 52.0, E: 65.0, F: 80.0}
