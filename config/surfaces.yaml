# Burckhardt tyre-road friction (Eq. 26): mu = [C1 (1 - exp(-C2 s)) - C3 s] exp(-C4 s v)
# scale_to_peak > 0 rescales the curve so its peak at v = 0 equals that value.
/**:
  ros__parameters:
    surfaces:
      asphalt_dry:            {c1: 1.029,  c2: 17.16,  c3: 0.523,  c4: 0.035, scale_to_peak: 0.0}  # paper Table 1
      asphalt_wet:            {c1: 0.857,  c2: 33.822, c3: 0.347,  c4: 0.035, scale_to_peak: 0.0}  # paper Table 1
      asphalt_dry_burckhardt: {c1: 1.2801, c2: 23.99,  c3: 0.52,   c4: 0.035, scale_to_peak: 0.0}  # Kiencke & Nielsen
      concrete_dry:           {c1: 1.1973, c2: 25.168, c3: 0.5373, c4: 0.035, scale_to_peak: 0.0}
      cobblestone_dry:        {c1: 1.3713, c2: 6.4565, c3: 0.6691, c4: 0.035, scale_to_peak: 0.0}
      cobblestone_wet:        {c1: 0.4004, c2: 33.708, c3: 0.1204, c4: 0.035, scale_to_peak: 0.0}
      snow:                   {c1: 0.1946, c2: 94.129, c3: 0.0646, c4: 0.035, scale_to_peak: 0.0}
      ice:                    {c1: 0.05,   c2: 306.39, c3: 0.0,    c4: 0.035, scale_to_peak: 0.0}
      asphalt_dry_mu08:       {c1: 1.029,  c2: 17.16,  c3: 0.523,  c4: 0.035, scale_to_peak: 0.8}  # Table 4 mu_dry
      asphalt_wet_mu04:       {c1: 0.857,  c2: 33.822, c3: 0.347,  c4: 0.035, scale_to_peak: 0.4}  # Table 4 mu_wet
