use super::*;

#[test]
fn new_film_is_valid_and_mismatches_are_caught() {
    let mut f = Film::new(3, 2);
    assert!(f.validate().is_ok());
    assert_eq!(f.index(2, 1), 5);
    f.depth.pop();
    assert!(f.validate().unwrap_err().to_string().contains("depth"));
    assert!(Film::new(0, 2).validate().is_err());
    let mut f = Film::new(3, 2);
    f.face_channels.push(FilmChannel { name: "check.volume".into(), values: vec![0.0; 6] });
    assert!(f.validate().is_ok());
    f.face_channels.push(FilmChannel { name: "check.volume".into(), values: vec![0.0; 6] });
    assert!(f.validate().unwrap_err().to_string().contains("twice"));
    f.face_channels[1] = FilmChannel { name: "N.X".into(), values: vec![0.0; 6] };
    assert!(f.validate().unwrap_err().to_string().contains("built-in"));
    f.face_channels[1] = FilmChannel { name: "x".into(), values: vec![0.0; 5] };
    assert!(f.validate().unwrap_err().to_string().contains("x has 5 entries"));
    assert!(channel_name_problem("check intersection").is_some());
    assert!(channel_name_problem("").is_some());
}
