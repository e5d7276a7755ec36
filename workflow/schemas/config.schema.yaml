$schema: "https://json-schema.org/draft/2020-12/schema"
description: cavrheo configuration (config/config.yaml)
type: object
additionalProperties: false
definitions:
  positive: {type: number, exclusiveMinimum: 0}
  gel:
    type: object
    additionalProperties: false
    required: [youngs_modulus_kpa, c10_kpa, viscosity_pa_s, prony]
    properties:
      youngs_modulus_kpa: {$ref: "#/definitions/positive"}
      c10_kpa: {$ref: "#/definitions/positive"}
      viscosity_pa_s: {type: number, minimum: 0}
      surface_tension_n_m: {type: number, minimum: 0, default: 0.072}
      density_kg_m3: {$ref: "#/definitions/positive", default: 1000.0}
      work_of_fracture_kj_m3: {$ref: "#/definitions/positive", default: 20.0}
      prony:
        type: object
        additionalProperties: false
        required: [g1, g2, tau1_min, tau2_min]
        properties:
          g1: {type: number, minimum: 0, maximum: 1}
          g2: {type: number, minimum: 0, maximum: 1}
          tau1_min: {$ref: "#/definitions/positive"}
          tau2_min: {$ref: "#/definitions/positive"}
properties:
  data_dir: {type: string, default: ""}
  only_samples:
    type: array
    items: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}
    default: []
  demo:
    type: object
    additionalProperties: false
    properties:
      dir: {type: string, default: results/demo}
      seed: {type: integer, minimum: 0, default: 20261214}
      width_px: {type: integer, minimum: 64, default: 640}
      height_px: {type: integer, minimum: 64, default: 360}
      codec: {enum: [libx264, libx265], default: libx264}
      crf: {type: integer, minimum: 0, maximum: 51, default: 16}
      ve_roughness_rms: {type: number, minimum: 0, maximum: 0.05, default: 0.006}
      gels: {type: array, items: {enum: [E, VE]}, minItems: 1}
      rates_ul_min: {type: array, items: {$ref: "#/definitions/positive"}, minItems: 1}
      batches: {type: array, items: {type: integer, minimum: 1}, minItems: 1}
      pressure_model: {enum: [ramp, balance], default: ramp}
  camera:
    type: object
    additionalProperties: false
    required: [fps, um_per_px]
    properties:
      fps: {$ref: "#/definitions/positive"}
      um_per_px: {$ref: "#/definitions/positive"}
  segment:
    type: object
    additionalProperties: false
    properties:
      n_qc_frames: {type: integer, minimum: 0, maximum: 20, default: 4}
      n_background: {type: integer, minimum: 1, default: 10}
      n_confirm: {type: integer, minimum: 1, default: 3}
      onset_contrast: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.02}
      onset_noise_k: {$ref: "#/definitions/positive", default: 6.0}
      needle_contrast: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.25}
      needle_margin_px: {type: number, minimum: 0, default: 2.0}
      min_light_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.25}
      ray_spacing_px: {$ref: "#/definitions/positive", default: 1.5}
      min_rays: {type: integer, minimum: 8, default: 96}
      max_rays: {type: integer, minimum: 8, default: 128}
      sample_step_px: {type: number, exclusiveMinimum: 0, maximum: 4, default: 1.0}
      n_harmonics: {type: integer, minimum: 2, default: 24}
      min_rim_contrast: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.02}
      rim_noise_k: {$ref: "#/definitions/positive", default: 4.0}
      min_coverage: {type: number, minimum: 0, maximum: 1, default: 0.5}
      max_edge_width_px: {$ref: "#/definitions/positive", default: 4.0}
      max_edge_width_fraction: {$ref: "#/definitions/positive", default: 0.10}
      min_semi_minor_px: {type: number, minimum: 0, default: 9.0}
      max_jitter_noise: {$ref: "#/definitions/positive", default: 4.0}
      max_jitter_fraction: {$ref: "#/definitions/positive", default: 0.02}
      max_ellipse_residual_noise: {$ref: "#/definitions/positive", default: 3.0}
      max_ellipse_residual_fraction: {$ref: "#/definitions/positive", default: 0.03}
      min_visible_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.3}
      max_clipped_ar_sd: {$ref: "#/definitions/positive", default: 0.02}
      max_clipped_r_eff_sd_fraction: {$ref: "#/definitions/positive", default: 0.01}
      max_unclipped_r_eff_sd_fraction: {$ref: "#/definitions/positive", default: 0.015}
      collapse_area_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5}
      collapse_contrast_fraction: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5}
      max_unsure_run: {type: integer, minimum: 1, default: 12}
      correct_edge_blur: {type: boolean, default: true}
      measure_rebounds: {type: boolean, default: true}
      fit_edge_profile: {type: boolean, default: true}
      rim_flat_fraction: {type: number, minimum: 0, maximum: 1, default: 0.05}
      deblur_tips: {type: boolean, default: true}
      fit_small_bubbles: {type: boolean, default: false}
      tip_curvature_blur: {type: number, exclusiveMinimum: 0, default: 0.2}
      bright_bubble: {type: [string, boolean], pattern: "^auto$", default: false}
      polarity_min_fill: {type: number, minimum: 0, maximum: 1, default: 0.4}
      polarity_max_aspect: {type: number, minimum: 1, default: 4.0}
      front_rim_reach: {type: number, minimum: 0, maximum: 1, default: 0.3}
      transfer:
        description: >-
          Transfer curve of the grey levels, used where the sub-pixel edge is placed:
          auto (the file's color_trc tag, else linear: the grey levels as they are), or
          linear, bt709, srgb, hlg, pq, a gamma number; optional :limited / :full.
          Set bt709 for phone movies whose tag was lost (re-exported, e.g. MJPEG AVI).
        type: [string, number]
        pattern: "^(auto|((linear|bt709|srgb|hlg|pq|(gamma ?)?[0-9]+(\\.[0-9]+)?)(:(limited|full))?))$"
        minimum: 0.2
        maximum: 5
        default: auto
      fading_rim: {type: boolean, default: true}
      rolling_shutter_readout_ms: {type: [string, number], pattern: "^auto$", minimum: 0, default: auto}
      rolling_shutter_min_significance: {$ref: "#/definitions/positive", default: 4.0}
  qc:
    type: object
    additionalProperties: false
    properties:
      movie: {type: boolean, default: true}
      margin_frames: {type: integer, minimum: 0, maximum: 1000, default: 6}
      max_width_px: {type: integer, minimum: 64, maximum: 7680, default: 640}
      crf: {type: integer, minimum: 0, maximum: 51, default: 26}
      fps: {$ref: "#/definitions/positive", default: 24}
  pressure:
    type: object
    additionalProperties: false
    properties:
      value_unit: {enum: [counts, volts, kpa, psi], default: counts}
      range_psi: {$ref: "#/definitions/positive", default: 30.0}
      supply_v: {$ref: "#/definitions/positive", default: 5.0}
      band_low: {type: number, minimum: 0, maximum: 1, default: 0.1}
      band_high: {type: number, minimum: 0, maximum: 1, default: 0.9}
      adc_bits: {type: integer, minimum: 1, maximum: 32, default: 10}
      adc_ref_v: {$ref: "#/definitions/positive", default: 5.0}
      zero_from_baseline: {type: boolean, default: true}
      max_dropped_fraction: {type: number, minimum: 0, maximum: 1, default: 0.05}
  needle:
    type: object
    additionalProperties: false
    required: [inner_radius_um]
    properties:
      inner_radius_um: {$ref: "#/definitions/positive"}
  gels:
    type: object
    minProperties: 1
    additionalProperties: {$ref: "#/definitions/gel"}
  materials:
    type: object
    additionalProperties: false
    properties:
      held_strain: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.10}
  kinetics:
    type: object
    additionalProperties: false
    properties:
      min_points: {type: integer, minimum: 4, default: 8}
      allow_richards: {type: boolean, default: true}
      ar_turn_method:
        enum: [split_cubic, lepski, local_cubic, spline, piecewise_parabola]
        default: split_cubic
      ar_turn_k_sigma: {$ref: "#/definitions/positive", default: 3.0}
      ar_turn_min_rise_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.05}
  rayleigh_plesset:
    type: object
    additionalProperties: false
    properties:
      p_g0_kpa: {$ref: "#/definitions/positive", default: 101.325}
      p_v_kpa: {type: number, minimum: 0, default: 2.339}
      polytropic_k: {$ref: "#/definitions/positive", default: 1.0}
  mechanics:
    type: object
    additionalProperties: false
    properties:
      level: {enum: [auto, closed_form, fe_1d, fe_axisym], default: auto}
      tolerance: {$ref: "#/definitions/positive", default: 0.01}
      use_fitted_materials: {type: boolean, default: false}
      outer_radius_mm: {$ref: "#/definitions/positive", default: 7.0}
      wall: {enum: [sliding, bonded], default: sliding}
  rheometry:
    type: object
    additionalProperties: false
    properties:
      elastic_model: {enum: [neo_hookean, quadratic], default: neo_hookean}
      quadratic_alpha: {type: number, minimum: 0, default: 0.0}
      critical_stretch: {enum: [instability, measured], default: instability}
      reference: {enum: [growth_r0, needle], default: growth_r0}
      mu_source: {enum: [compression, e_nic], default: compression}
      max_condition: {type: number, exclusiveMinimum: 1, default: 10.0}
      max_rel_ci_mu: {$ref: "#/definitions/positive", default: 0.10}
      max_rel_ci_eta: {$ref: "#/definitions/positive", default: 0.10}
      ar_threshold: {type: number, minimum: 1, default: 1.2}
      min_points: {type: integer, minimum: 3, default: 8}
      clock_nuisance: {type: boolean, default: true}
      steady_sampling: {type: boolean, default: true}
      movie_collapse_se_frames: {type: number, minimum: 0, default: 0.2887}
      collapse_instant: {enum: [shrink, midpoint], default: shrink}
      movie_exposure_frames: {type: number, minimum: 0, maximum: 1, default: 0.5}
      growth_uncertainty: {type: boolean, default: true}
      mu_fixed_rel_sd: {type: number, minimum: 0, default: 0.05}
      eta_reported: {enum: [joint, identified, fixed_mu], default: joint}
      identify_by: {enum: [bound, interval], default: bound}
      max_closure_ratio: {type: number, exclusiveMinimum: 0, default: 2.0}
required: [camera, needle, gels, pressure, demo, segment, materials, kinetics, rayleigh_plesset, mechanics, rheometry]
