# actor/: filled in by later issues.
