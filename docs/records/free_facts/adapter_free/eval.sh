#!/bin/bash
# The adapter tuned on the `free` set's sentences: the held-out free-form sets as written, the vocabulary's phrasings, and the shipped adapter on the same (issue 40's adapter lever).
cd /work/main
A=/work/runs/free_adapter/lora_free
O=/work/runs/free_adapter
when2ask-manip planner-eval --adapter $A --read-facts raw --phrasings free_fresh,free_caption --json --out $O/tuned_raw_heldout.json > $O/tuned_raw_heldout.log 2>&1
when2ask-manip planner-eval --adapter $A --phrasings train,heldout,fresh --json --out $O/tuned_vocabulary.json > $O/tuned_vocabulary.log 2>&1
when2ask-manip planner-eval --adapter $A --read-facts raw --phrasings free --json --out $O/tuned_raw_free.json > $O/tuned_raw_free.log 2>&1
when2ask-manip planner-eval --read-facts raw --phrasings free_caption --json --out $O/shipped_raw_caption.json > $O/shipped_raw_caption.log 2>&1
echo finished
