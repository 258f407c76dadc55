# Sourced by the scripts that evaluate models on the held-out set: appends to the array
# `families` the `--family` flags of its 12 families (T80U4, T100U4 and T120U4 of every
# structure; Mixed at range 1.8 for T80U4 and T100U4, as in the paper's scale tests, every
# other family at 2.0, as in its structure tests).
for size in T80U4 T100U4 T120U4; do
  for structure in mixed divergent convergent long-chain; do
    if [ "$structure" = mixed ] && [ "$size" != T120U4 ]; then
      families+=(--family "$size")
    else
      families+=(--family "$size-$structure@2.0")
    fi
  done
done
