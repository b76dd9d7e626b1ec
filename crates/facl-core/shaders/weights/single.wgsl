// A batch's weights in one binding (the common case: the batch fits the adapter's limit).
// Rules are interleaved: slot s holds one rule's (actor, critic) consequents, so that one access
// moves both. The binding `weights0` is declared by the generated header.

fn consequents_load(slot: u32) -> vec2<f32> {
    return weights0[slot];
}

fn consequents_store(slot: u32, value: vec2<f32>) {
    weights0[slot] = value;
}
