schema_version: "1"
stages: []
