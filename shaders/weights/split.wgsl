// A batch's weights split over four bindings, so that no binding exceeds the adapter's limit:
// word w lives in binding w / words_per_binding. Used only when a batch needs it (a switch
// per access costs about a fifth of a step on lavapipe).

@group(0) @binding(5) var<storage, read_write> weights0: array<f32>;
@group(0) @binding(6) var<storage, read_write> weights1: array<f32>;
@group(0) @binding(7) var<storage, read_write> weights2: array<f32>;
@group(0) @binding(8) var<storage, read_write> weights3: array<f32>;

fn weight_load(word: u32) -> f32 {
    let binding = word / control.words_per_binding;
    let offset = word - binding * control.words_per_binding;
    switch binding {
        case 0u: { return weights0[offset]; }
        case 1u: { return weights1[offset]; }
        case 2u: { return weights2[offset]; }
        default: { return weights3[offset]; }
    }
}

fn weight_store(word: u32, value: f32) {
    let binding = word / control.words_per_binding;
    let offset = word - binding * control.words_per_binding;
    switch binding {
        case 0u: { weights0[offset] = value; }
        case 1u: { weights1[offset] = value; }
        case 2u: { weights2[offset] = value; }
        default: { weights3[offset] = value; }
    }
}
