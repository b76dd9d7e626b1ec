// A batch's weights split over four bindings, so that no binding exceeds the adapter's limit:
// slot s (one rule's (actor, critic) pair, two words) lives in binding s / slots_per_binding,
// with slots_per_binding = words_per_binding / 2 (the host keeps it even). Used only when a
// batch needs it (a wave of single-binding batches is the default): lavapipe executes the whole
// switch at every access, which made territory 1v2 at 1,024 trials take 2.6× as long. The
// bindings `weights0` … `weights3` are declared by the generated header.

fn consequents_load(slot: u32) -> vec2<f32> {
    let slots_per_binding = control.words_per_binding / 2u;
    let binding = slot / slots_per_binding;
    let offset = slot - binding * slots_per_binding;
    switch binding {
        case 0u: { return weights0[offset]; }
        case 1u: { return weights1[offset]; }
        case 2u: { return weights2[offset]; }
        default: { return weights3[offset]; }
    }
}

fn consequents_store(slot: u32, value: vec2<f32>) {
    let slots_per_binding = control.words_per_binding / 2u;
    let binding = slot / slots_per_binding;
    let offset = slot - binding * slots_per_binding;
    switch binding {
        case 0u: { weights0[offset] = value; }
        case 1u: { weights1[offset] = value; }
        case 2u: { weights2[offset] = value; }
        default: { weights3[offset] = value; }
    }
}
