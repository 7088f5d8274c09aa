"""The benchmark's engines, apart from the verbs that call them: clutter.py runs the clutter
protocol (scenes of several objects, cleared attempt by attempt)."""
