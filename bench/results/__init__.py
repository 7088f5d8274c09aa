"""Result files and what reads them: summaries, run folders, paired comparisons, the CI gate, README tables."""
