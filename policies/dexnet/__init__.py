"""A Dex-Net 2.0-style policy: sampler.py (antipodal pairs on depth edges), crops.py (the
aligned GQ-CNN input), model.py (the grasp-quality network), train.py (`bench train
dexnet`), scoring.py (learned and analytic scorers), cem.py (cross-entropy search) and
policy.py (the `dexnet` policy)."""

from policies.dexnet.policy import DexNet

__all__ = ["DexNet"]
