"""Pixel-wise rectangle detectors, GG-CNN and GR-ConvNet, sharing one representation:
maps.py paints and decodes the four maps, nets.py holds both networks, train.py the
`bench train ggcnn|grconvnet` task and policy.py the `ggcnn` and `grconvnet` policies."""
