// The workgroup reduction of shaders/cwt_mexican_hat.wgsl with subgroup operations, for
// adapters that have them (src/gpu/shaders.rs appends this file; the device needs
// `Features::SUBGROUP`): within each subgroup the largest value (subgroupMax) and the smallest index that
// holds it (subgroupMin), so ties still go to the first in (scale, sample) order; then one
// candidate per subgroup through workgroup memory, folded by thread 0 with `beats`. Three
// barriers instead of log2(WORKGROUP_SIZE) + 1. The same candidate as the tree for finite
// values (the values are |·| ≥ 0, or the −1 of a thread without a sample).

struct Ids {
    @builtin(local_invocation_index) lid: u32,
    @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_id) subgroup: u32,
    @builtin(num_subgroups) subgroups: u32,
}

fn reduce_workgroup(ids: Ids) {
    let value = best_value[ids.lid];
    let index = best_index[ids.lid];
    let top = subgroupMax(value);
    let first = subgroupMin(select(NO_INDEX, index, value == top));
    // Every thread has read its own slot before a subgroup's result overwrites slot s.
    workgroupBarrier();
    if (ids.lane == 0u) {
        best_value[ids.subgroup] = top;
        best_index[ids.subgroup] = first;
    }
    workgroupBarrier();
    if (ids.lid == 0u) {
        var v = best_value[0];
        var i = best_index[0];
        for (var s = 1u; s < ids.subgroups; s++) {
            if (beats(best_value[s], best_index[s], v, i)) {
                v = best_value[s];
                i = best_index[s];
            }
        }
        best_value[0] = v;
        best_index[0] = i;
    }
    workgroupBarrier();
}
