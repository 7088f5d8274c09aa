"""One module per `bench` verb: what the verb does; bench.cli only parses its arguments."""
