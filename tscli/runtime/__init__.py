"""The deployment runtime: a trained policy driving robots through IK and feasibility, with the
layers a real cell adds on top (safety filter, stall handover). `taskspace eval` and `render`
run policies through it; training never imports it (only its `[eval]` config table)."""
