$schema: "https://json-schema.org/draft/2020-12/schema"
description: one row of materials.tsv (data contract section 1)
type: object
properties:
  gel: {type: string, minLength: 1}
  specimen: {type: [string, integer]}
  test: {enum: [compression, relaxation]}
  path: {type: string, minLength: 1}
required: [gel, specimen, test, path]
