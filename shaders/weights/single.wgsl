// A batch's weights in one binding (the common case: the batch fits the adapter's limit).

@group(0) @binding(5) var<storage, read_write> weights0: array<f32>;

fn weight_load(word: u32) -> f32 {
    return weights0[word];
}

fn weight_store(word: u32, value: f32) {
    weights0[word] = value;
}
