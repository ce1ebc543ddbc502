//! Camera and light for rendering objects: Vulkan clip space (y down,
//! depth 0..1), eye space looking down -z with y up, marker space z up.
#![forbid(unsafe_code)]

use glam::{Mat4, Vec3, Vec4};

/// Perspective projection into Vulkan clip space (y flipped, depth 0..1).
pub fn perspective(fovy_deg: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let f = 1.0 / (fovy_deg.to_radians() * 0.5).tan();
    Mat4::from_cols(
        Vec4::new(f / aspect, 0.0, 0.0, 0.0),
        Vec4::new(0.0, -f, 0.0, 0.0),
        Vec4::new(0.0, 0.0, far / (near - far), -1.0),
        Vec4::new(0.0, 0.0, near * far / (near - far), 0.0),
    )
}

/// Right-handed view matrix looking from `eye` at `target`.
pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// An orbit camera around `target` on the marker: yaw about z (0 = looking
/// along +y), pitch above the marker plane, distance in marker units.
pub fn orbit(yaw_deg: f32, pitch_deg: f32, distance: f32, target: Vec3) -> Mat4 {
    let (yaw, pitch) = (
        yaw_deg.to_radians(),
        pitch_deg.to_radians().clamp(-1.55, 1.55),
    );
    let dir = Vec3::new(
        yaw.sin() * pitch.cos(),
        -yaw.cos() * pitch.cos(),
        pitch.sin(),
    );
    look_at(target + dir * distance, target, Vec3::Z)
}

/// A point light in eye space from azimuth (0 = from the camera, positive
/// to the right) and elevation (positive up), `distance` from the eye.
pub fn light_in_eye_space(azimuth_deg: f32, elevation_deg: f32, distance: f32) -> Vec3 {
    let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vec3::new(a.sin() * e.cos(), e.sin(), a.cos() * e.cos()) * distance
}
