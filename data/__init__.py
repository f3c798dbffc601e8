"""The data stage: owner of the on-disk dataset format (layout, schema, writer, readers)."""
