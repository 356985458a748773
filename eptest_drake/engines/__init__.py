"""The core's engines: capsule gravity on the proof masses order by order (:mod:`.gravity`), the similarity
analysis (:mod:`.similarity`) and the proof-mass requirements (:mod:`.requirements`)."""
