"""Reading and writing data sets: Jacquard and Cornell folders, splits, scenes.jsonl."""
