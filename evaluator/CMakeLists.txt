# evaluator/: filled in by later issues.
