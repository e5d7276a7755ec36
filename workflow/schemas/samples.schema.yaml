$schema: "https://json-schema.org/draft/2020-12/schema"
description: one row of samples.tsv (data contract section 1)
type: object
properties:
  sample: {type: string, pattern: "^[A-Za-z0-9_.-]+$"}
  gel: {type: string, minLength: 1}
  batch: {type: [string, integer]}
  rate_ul_min: {type: number, exclusiveMinimum: 0}
  movie: {type: string, minLength: 1}
  pressure: {type: [string, "null"]}
  fps: {type: [number, "null"], exclusiveMinimum: 0}
  um_per_px: {type: [number, "null"], exclusiveMinimum: 0}
  onset_frame: {type: string, pattern: "^([0-9]+)?$"}
  end_frame: {type: string, pattern: "^([0-9]+)?$"}
  roi_px: {type: string}
required: [sample, gel, batch, rate_ul_min, movie]
