// The workgroup reduction of shaders/cwt_mexican_hat.wgsl in workgroup memory only: a tree
// of log2(WORKGROUP_SIZE) steps, each behind a barrier (WORKGROUP_SIZE is a power of two,
// checked by the host). Appended to the kernels by src/gpu/shaders.rs.

struct Ids {
    @builtin(local_invocation_index) lid: u32,
}

fn reduce_workgroup(ids: Ids) {
    let lid = ids.lid;
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride /= 2u) {
        workgroupBarrier();
        if (lid < stride) {
            let ov = best_value[lid + stride];
            let oi = best_index[lid + stride];
            if (beats(ov, oi, best_value[lid], best_index[lid])) {
                best_value[lid] = ov;
                best_index[lid] = oi;
            }
        }
    }
    workgroupBarrier();
}
