"""DD-Net (Wang, Zheng, Gao, Huang, IROS 2021): grasps as fingertip pairs plus a centre.
labels.py paints the targets, model.py is the network, loss.py the loss, decode.py the
paper's Algorithm 1, train.py the `bench train` task and policy.py the `ddnet` policy."""

from policies.ddnet.policy import DDNet

__all__ = ["DDNet"]
