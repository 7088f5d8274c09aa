"""Training machinery shared by graspbench's learned policies: data over bench.data and
splits.json, view transforms and augmentation, the train loop with checkpoints, weights I/O."""
