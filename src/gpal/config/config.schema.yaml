# `x-fix` (not a JSON Schema keyword, ignored by validation): the advice a one-line error
# gives for a bad value of that key.
$schema: "https://json-schema.org/draft/2020-12/schema"
description: gpal workflow configuration
type: object
additionalProperties: false
required:
  [results_dir, report_sections, figures, raw_files, derived_dems, surfaces, noise_model, trial, strategies, stopping]
properties:
  plugin_step_seconds:
    type: number
    minimum: 0
    description: "seconds a plugin strategy may take to choose a cell (default gpal.strategies.plugins.STEP_SECONDS; 0: no limit; at most MAX_STEP_SECONDS there, checked where a rule names a plugin)"
  results_dir:
    type: string
    description: folder (relative to the repository) of every rule's outputs and logs
    pattern: "^[A-Za-z0-9_-][A-Za-z0-9_=.-]*(/[A-Za-z0-9_=.-]+)*$"
    not: {pattern: "(^|/)[.][.]?(/|$)"}
  report_sections:
    type: array
    minItems: 1
    uniqueItems: true
    items: {enum: [reproduction, followup]}
    description: the report sections rule all builds
  figures:
    type: object
    additionalProperties: false
    required: [format]
    properties:
      format:
        type: string
        description: >-
          the file format (and suffix) of every figure the workflow writes; animations
          stay GIF. The allowed values are the keys of gpal.figures.formats.FIGURE_FORMATS,
          which gpal.config.settings.config_schema sets as this key's enum
  grid_seconds:
    type: string
    description: "the `gpal bench grid` record the speed target prints in its section (b); empty: not measured"
  report_extras:
    type: array
    uniqueItems: true
    items: {enum: [benchmarks, animations]}
    description: outputs not in all that report_contents builds and shows
  raw_mirror:
    type: string
    description: folder searched recursively for raw files; empty = use upstream URLs
  raw_files:
    type: object
    additionalProperties:
      type: object
      additionalProperties: false
      required: [sha256]
      properties:
        sha256: {type: string, pattern: "^[0-9a-f]{64}$"}
        url: {type: ["string", "null"]}
  derived_dems:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[^/]+$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [source]
      properties:
        source: {type: string, description: "a raw_files entry"}
        encoding:
          enum: [band, red_green]
          description: "stored value: one band (default), or 256 * band 1 + band 2"
        band: {type: integer, minimum: 1}
        scale: {type: number, not: {const: 0}, description: "metres per stored unit"}
        offset: {type: number, description: "metres at stored value 0"}
        nodata: {type: ["number", "null"], description: "stored nodata (default: the file's)"}
        crs: {type: string, description: "PROJ string, when the file has no CRS"}
        corner_xy_m:
          type: array
          items: {type: number}
          minItems: 2
          maxItems: 2
          description: "top-left corner of an image without georeferencing (map metres)"
        cell_m: {type: number, exclusiveMinimum: 0}
        window:
          type: object
          additionalProperties: false
          required: [row, col, height, width]
          properties:
            row: {type: integer, minimum: 0}
            col: {type: integer, minimum: 0}
            height: {type: integer, minimum: 1}
            width: {type: integer, minimum: 1}
      dependentRequired:
        corner_xy_m: [cell_m]
        cell_m: [corner_xy_m]
  catalog:
    type: object
    description: >-
      surface catalog entries merged over src/gpal/data/catalog.yaml (each validated against
      src/gpal/data/catalog.schema.yaml)
  surfaces:
    type: array
    minItems: 1
    uniqueItems: true
    items: {$ref: "#/$defs/surface"}
  noise_model:
    enum: [gaussian, uniform]
  surface_budgets:
    type: object
    description: >-
      surface -> its sample budget (trials on it run with budget_samples); a surface not
      listed gets ceil(budget_fraction x cells)
    propertyNames: {$ref: "#/$defs/surface"}
    additionalProperties: {$ref: "#/$defs/budget_samples"}
  trial:
    type: object
    additionalProperties: false
    required: [base_seed, n0, budget_fraction, fit]
    properties:
      base_seed: {type: integer, minimum: 0, x-fix: "use an integer >= 0"}
      n0: {type: integer, minimum: 1, x-fix: "use an integer >= 1 (the paper uses 10)"}
      budget_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, x-fix: "use a fraction in (0, 1], e.g. 0.5"}
      variance_stop: {type: ["number", "null"], exclusiveMinimum: 0, x-fix: "use a positive number, or null for none"}
      fit: {$ref: "#/$defs/fit"}
  strategies:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[a-z][a-z0-9_]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [seeds]
      properties:
        horizons:
          description: "default: every horizon the strategy declares (@register)"
          type: array
          minItems: 1
          uniqueItems: true
          items: {type: string, pattern: "^([1-9][0-9]*|global)$"}
        seeds: {type: integer, minimum: 0, description: "0 switches the strategy off"}
        fit: {$ref: "#/$defs/fit"}
  validation:
    type: object
    additionalProperties: false
    required: [surfaces, horizons, first_seed, seeds]
    properties:
      surfaces:
        type: array
        items: {$ref: "#/$defs/surface"}
      horizons:
        type: array
        items: {type: string, pattern: "^([1-9][0-9]*|global)$"}
      first_seed: {type: integer, minimum: 0, description: "seeds first_seed .. first_seed+seeds-1"}
      seeds: {type: integer, minimum: 1}
      shadow:
        type: object
        additionalProperties: false
        required: [surfaces, horizons, seeds, every]
        properties:
          surfaces:
            type: array
            items: {$ref: "#/$defs/surface"}
          horizons:
            type: array
            items: {type: string, pattern: "^([1-9][0-9]*|global)$"}
          seeds: {type: array, items: {type: integer, minimum: 0}}
          every: {type: integer, minimum: 1}
  reference:
    type: object
    additionalProperties: false
    required: [stall_seconds, plotting]
    description: the authors' scripts run beside gpal (target reference, docs/reference.md)
    properties:
      stall_seconds:
        type: number
        exclusiveMinimum: 0
        description: a policy without a new model for this long ends as a stall (D6)
      plotting: {type: boolean, description: "keep the scripts' per-step figures (D14)"}
      max_iterations:
        type: ["integer", "null"]
        minimum: 1
        description: cap on the scripts' loop length (short test runs; null = theirs)
      followup:
        description: the follow-up's scripts on its design (null = not run)
        anyOf:
          - type: "null"
          - $ref: "#/$defs/reference_study"
            properties:
              surfaces:
                items: {enum: [parabola_uniform, townsend_coarse_uniform, lunar_6km_uniform]}
      paper:
        description: the seed paper's GP script on its design (null = not run)
        anyOf:
          - type: "null"
          - $ref: "#/$defs/reference_study"
            properties:
              surfaces:
                items: {enum: [parabola, parabola_noisy, lunar_3km, lunar_6km]}
  metrics:
    type: object
    additionalProperties: false
    properties:
      min_settled:
        type: integer
        minimum: 1
        description: "models a converged trial's RMSE stays settled for (default gpal.database.metrics.MIN_SETTLED)"
  stopping:
    type: object
    additionalProperties: false
    required: [stop, rules, evaluation]
    properties:
      stop:
        description: "a rule that ends every trial early; null: the budget ends it (the paper's design); the allowed names come from the registered rules (gpal.stopping.RULES)"
      rules: {$ref: "#/$defs/stopping_rules"}
      evaluation:
        type: object
        additionalProperties: false
        required: [strategies, candidates]
        properties:
          strategies:
            type: array
            minItems: 1
            items: {type: string}
            description: "strategies whose trials choose the parameters and state the goal"
          candidates:
            type: object
            additionalProperties: false
            description: "per rule, per parameter: the values tried on the choosing half (a combined rule without any: the product of its members' candidates); the properties come from the registered rules' parameters"
$defs:
  reference_study:
    type: object
    additionalProperties: false
    required: [surfaces, seeds, gpal_configs, gpal_results]
    properties:
      surfaces:
        type: array
        minItems: 1
        uniqueItems: true
        description: gpal surfaces whose twins the study's scripts run
      seeds: {type: integer, minimum: 1, description: "seeds 0..seeds-1 of every script"}
      blind_seeds:
        type: integer
        minimum: 0
        description: seeds of a science-blind script (default seeds; 0 = not run)
      gpal_configs:
        type: array
        minItems: 1
        items: {type: string}
        description: config files (merged in order) of gpal's run of the same design
      gpal_results:
        type: string
        pattern: "^[A-Za-z0-9_-][A-Za-z0-9_=.-]*(/[A-Za-z0-9_=.-]+)*$"
        description: the results folder that run writes (its database is gpal's side)
      choices:
        description: >-
          gpal's run with the scripts' choices where gpal alone misses a claim (the seed
          paper's only; null = not run): its config files and results folder
        anyOf:
          - type: "null"
          - type: object
            additionalProperties: false
            required: [configs, results]
            properties:
              configs: {type: array, minItems: 1, items: {type: string}}
              results:
                type: string
                pattern: "^[A-Za-z0-9_-][A-Za-z0-9_=.-]*(/[A-Za-z0-9_=.-]+)*$"
  budget_samples:
    type: integer
    minimum: 1
    description: a fixed number of samples per trial, initial walk included
    x-fix: "use a positive number of samples, e.g. 109"
  stopping_rules:
    type: object
    additionalProperties: false
    description: "parameters of the stopping rules (defaults: src/gpal/stopping/<rule>.py); the properties come from the registered rules (gpal.stopping.RULES)"
  rule_list:
    type: array
    minItems: 2
    uniqueItems: true
    description: "the rules a combined rule is made of; the allowed names are the registered rules that are not combined ones"
  surface:
    type: string
    description: a surface name; the workflow sets the allowed names from the catalog
  fit:
    type: object
    additionalProperties: false
    properties:
      mode: {description: "paper or fast; the workflow sets the allowed modes from gpal.gp.schedule.MODES (default DEFAULT_MODE)"}
      iterations: {type: integer, minimum: 1}
      lr: {type: number, exclusiveMinimum: 0}
      warm_iterations: {type: integer, minimum: 0, description: "0 = cold refits (validated)"}
      refit_growth: {type: number, minimum: 0}
      dense_until: {type: integer, minimum: 0}
      cost_knee: {type: integer, minimum: 1}
      final_refit_max: {type: integer, minimum: 0}
      precision: {description: "float64 (default) or float32 (paper mode only, as the authors' scripts run); the workflow sets the allowed values from gpal.gp.schedule.PRECISIONS"}
