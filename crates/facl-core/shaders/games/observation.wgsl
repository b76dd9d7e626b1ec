// The observation features, the twin of `src/games/observation.rs`. Needs from the composed
// header BODIES, LANDMARK_SLOTS and the codes FEATURE_* and REFERENCE_*; composed after body.wgsl.

// One input feature: kind FEATURE_*, measured against a body or a landmark (REFERENCE_*).
struct Feature {
    kind: u32,
    subject_kind: u32,
    subject: u32,
}

fn reference_point(feature: Feature, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>) -> vec2<f32> {
    switch feature.subject_kind {
        case REFERENCE_LANDMARK: {
            return (*landmarks)[feature.subject];
        }
        case REFERENCE_BODY, default: {
            let body = (*bodies)[feature.subject];
            return vec2<f32>(body.x, body.y);
        }
    }
}

fn observe(feature: Feature, me: u32, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>) -> f32 {
    let own = (*bodies)[me];
    if feature.kind == FEATURE_HEADING {
        return own.heading;
    }
    let point = reference_point(feature, bodies, landmarks);
    switch feature.kind {
        case FEATURE_DX: {
            return point.x - own.x;
        }
        case FEATURE_DY: {
            return point.y - own.y;
        }
        case FEATURE_DISTANCE: {
            return length(point - vec2<f32>(own.x, own.y));
        }
        case FEATURE_RELATIVE_BEARING: {
            return wrap_angle(line_of_sight(own, point.x, point.y) - own.heading);
        }
        case FEATURE_ASPECT: {
            let viewer = (*bodies)[feature.subject];
            return wrap_angle(polar_angle(own.x - point.x, own.y - point.y) - viewer.heading);
        }
        case FEATURE_BEARING, default: {
            return line_of_sight(own, point.x, point.y);
        }
    }
}
